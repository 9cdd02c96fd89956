"""The world behind the loop: what is real (frames, navigation, thrusters, the clock) in one object.

Two kinds: the simulator (``usvdash.sim.backend.SimBackend``, simulated seconds, stepped by the
loop) and real devices (``DeviceBackend``: any frame source, navigation source and actuator
from the registries, on the wall clock). The loop, guidance, control and the API see only this
protocol; the composition root (``usvdash.live``) picks one.
"""

from __future__ import annotations

import time
from typing import Protocol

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
