"""The embedded simulator's camera as a frame source.

The source never steps the world (the live loop owns sim time); it renders a frame when sim
time has moved on by a camera period, like a real camera that exposes at its own rate.
"""

from __future__ import annotations

import contextlib
import math
import threading
from typing import Any, Protocol

from usvdash.errors import ConfigError
from usvdash.pipeline.sources.base import SourceBase
from usvdash.types import CameraFrame


class RenderableWorld(Protocol):
    """What the source needs of ``usvdash.sim.World``."""

    @property
    def t_s(self) -> float: ...

    def render(self) -> CameraFrame: ...


class SimSource(SourceBase):
    """Frames rendered from ``world`` at most once per camera period of sim time.

    Args:
        world: the simulator world (``world.render() -> CameraFrame``, ``world.t_s``).
        fps: camera rate in sim time; None renders whenever ``world.t_s`` changed.
        lock: held while rendering, if the world is stepped from another thread.
    """

    def __init__(
        self, world: RenderableWorld, fps: float | None = None, *, lock: Any = None
    ) -> None:
        super().__init__()
        if not callable(getattr(world, "render", None)) or not hasattr(world, "t_s"):
            raise ConfigError("source sim needs world= with render() and t_s (usvdash.sim.World)")
        if fps is not None and not (isinstance(fps, int | float) and 0 < fps <= 1000):
            raise ConfigError(f"source sim fps must be in (0, 1000], got {fps!r}")
        self.world = world
        self.period_s = None if fps is None else 1.0 / float(fps)
        self._lock: Any = lock if lock is not None else contextlib.nullcontext()
        self._rendered_t_s = -math.inf  # sim time of the last frame rendered
        self._due_t_s = -math.inf  # sim time the next frame is due
        self._guard = threading.Lock()

    def read(self) -> CameraFrame | None:
        """A new frame if sim time advanced by a camera period since the last one, else None."""
        if self.closed:
            return None
        with self._guard, self._lock:
            t_s = float(self.world.t_s)
            if t_s < self._rendered_t_s:  # the world was reset: start the camera clock again
                self._due_t_s = -math.inf
            if self.period_s is None:
                if t_s <= self._rendered_t_s:
                    return None
            else:
                if t_s < self._due_t_s - 1e-9:
                    return None
                # Keep the camera's own schedule: sim time moves in control steps (20 ms), and
                # "a period since the last render" would round 33 ms up to 40 ms (25 Hz, not 30).
                # After a gap of a whole period (or at the first frame) the schedule restarts here.
                behind_s = t_s - self._due_t_s
                self._due_t_s = (t_s if behind_s >= self.period_s else self._due_t_s) + self.period_s
            self._rendered_t_s = t_s
            return self.world.render()
