"""The world behind the loop: what is real (frames, navigation, thrusters, the clock) in one object.

Two kinds: the simulator (``usvdash.sim.backend.SimBackend``, simulated seconds, stepped by the
loop) and real devices (``DeviceBackend``: any frame source, navigation source and actuator
from the registries, on the wall clock). The loop, guidance, control and the API see only this
protocol; the composition root (``usvdash.live``) picks one.
"""

from __future__ import annotations

import time
from typing import Any, Protocol, cast

from usvdash.control.actuators.registry import Actuator
from usvdash.pipeline.nav.base import NavSource
from usvdash.pipeline.sources.base import FrameSource
from usvdash.types import Thrust


class WorldBackend(Protocol):
    """Frames, navigation, actuation and the clock of one world."""

    is_simulated: bool
    frames: FrameSource
    nav: NavSource
    actuator: Actuator

    def now_s(self) -> float:
        """The loop's clock in seconds (monotonic)."""
        ...

    def advance(self, thrust: Thrust, dt_s: float) -> None:
        """Called once per control period after ``thrust`` was sent (the simulator steps here)."""
        ...

    def close(self) -> None: ...


class SimulatedWorld(WorldBackend, Protocol):
    """A simulated world's extra controls: its truth and weather, and a restart (the dashboard's sim panel)."""

    def truth(self) -> dict[str, Any]: ...

    def poses(self) -> dict[str, Any]:
        """The USV's and the target's true poses (``x_m``, ``y_m``, ``psi_rad``, ``u_m_s``)."""
        ...

    def environment(self) -> dict[str, Any]: ...

    def set_environment(self, **changes: Any) -> dict[str, Any]: ...

    def reset(self, seed: int | None = None) -> None: ...


def simulator_of(backend: WorldBackend) -> SimulatedWorld | None:
    """``backend`` as a simulated world, or None for real devices (and recordings)."""
    return cast(SimulatedWorld, backend) if backend.is_simulated else None


class DeviceBackend:
    """Real devices on the wall clock: nothing to step, time flows by itself."""

    is_simulated = False

    def __init__(self, frames: FrameSource, nav: NavSource, actuator: Actuator) -> None:
        self.frames, self.nav, self.actuator = frames, nav, actuator
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self._t0

    def advance(self, thrust: Thrust, dt_s: float) -> None:
        """The boat moves by itself."""

    def close(self) -> None:
        try:
            self.actuator.stop()
        finally:
            close = getattr(self.actuator, "close", None)
            if callable(close):
                close()
            self.frames.close()
            self.nav.close()
