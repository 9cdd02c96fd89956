"""The simulator as the loop's world: frames, navigation, actuation and the clock, in one place.

This module is the simulator's only face to the live loop (ARCHITECTURE.md): the loop reads frames
from ``frames``, a ``NavState`` from ``nav``, sends thrust to ``actuator`` and calls ``advance``
once per control period, on ``now_s()`` (simulated seconds). Any of the three plug-ins can be
replaced by a real one (a real camera over the simulated sea is not useful, but real thrusters
on a bench driven by the simulated boat are), and the loop cannot tell the difference.

``render=False`` gives frames without pixels (a blank image with the ground-truth box), for
trials with the ``oracle`` tracker that need no rendering.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from usvdash.config import Settings
from usvdash.control.actuators.registry import Actuator
from usvdash.control.actuators.sim import SimActuator
from usvdash.pipeline.nav.base import NavSource
from usvdash.pipeline.nav.sim import SimNav
from usvdash.pipeline.sources.base import FrameSource
from usvdash.pipeline.sources.sim import SimSource
from usvdash.sim.world import World
from usvdash.types import Box, CameraFrame, Thrust


class _TruthCamera:
    """Looks like the world to ``SimSource`` but renders nothing: ground truth on a blank image."""

    def __init__(self, world: World, truth_box: Callable[[], tuple[Box | None, Any]]) -> None:
        self._world = world
        self._truth_box = truth_box
        k = world.intrinsics
        self._blank = np.zeros((k.height_px, k.width_px, 3), np.uint8)

    @property
    def t_s(self) -> float:
        return self._world.t_s

    def render(self) -> CameraFrame:
        box, visibility = self._truth_box()
        return CameraFrame(self._blank, self._world.t_s, self._world.intrinsics, box, visibility)


class SimBackend:
    """The simulated world behind the loop.

    Args:
        settings: all settings (``sim`` for the world, ``simulated_vehicle`` for the boat).
        seed: overrides ``sim.seed``.
        render: render camera frames (False: ground truth on a blank image, for the oracle).
        frames, nav, actuator: real plug-ins that replace the simulated ones.
    """

    is_simulated = True

    def __init__(
        self,
        settings: Settings,
        *,
        seed: int | None = None,
        render: bool = True,
        frames: FrameSource | None = None,
        nav: NavSource | None = None,
        actuator: Actuator | None = None,
    ) -> None:
        self.world = World(settings.sim, seed=seed, vehicle=settings.simulated_vehicle)
        self.lock = threading.RLock()
        self._truth_at: tuple[float, tuple[Box | None, Any]] | None = None
        camera: Any = self.world if render else _TruthCamera(self.world, self._ground_truth)
        self.frames: FrameSource = frames or SimSource(
            camera, fps=settings.sim.camera.fps, lock=self.lock
        )
        self.nav: NavSource = nav or SimNav(world=self.world, lock=self.lock)
        self.actuator: Actuator = actuator or SimActuator(self.world)
        self._obstacles = [o.as_dict() for o in self.world.obstacles]

    # ------------------------------------------------------------------ the loop's side
    def now_s(self) -> float:
        """Simulated seconds since the start (or the last reset)."""
        return self.world.t_s

    def advance(self, thrust: Thrust, dt_s: float) -> None:
        """Integrate the world over one control period with the thrust that was sent."""
        with self.lock:
            self.world.step(thrust, dt_s)

    def close(self) -> None:
        self.actuator.stop()
        self.frames.close()
        self.nav.close()

    # ------------------------------------------------------------------ simulator controls (API)
    def truth(self) -> dict[str, Any]:
        """Ground truth for tests, trials and the 3D view: the target's box, range, poses, and
        ``obstacles`` (see ``obstacles()``) when there are any."""
        with self.lock:  # one instant for the box and the poses
            box, visibility = self._ground_truth()
            poses = self.poses()
        usv, target = poses["usv"], poses["target"]
        return {
            "box": list(box.as_tuple()) if box else None,
            "visibility": visibility,
            "range_m": float(math.hypot(target["x_m"] - usv["x_m"], target["y_m"] - usv["y_m"])),
            **poses,
            **({"obstacles": self.obstacles()} if self._obstacles else {}),
        }

    def poses(self) -> dict[str, Any]:
        """The USV's and the target's poses (cheap: no projection), for telemetry; with the other
        vessels (``vessels``: pose, hull size, the USV's COLREG role or None) when there are any."""
        with self.lock:
            usv, target = self.world.usv, self.world.target
            vessels = [{"x_m": b.x_m, "y_m": b.y_m, "psi_rad": b.psi_rad, "u_m_s": b.u_m_s,
                        "length_m": b.look.length_m, "beam_m": b.look.beam_m, "rule": rule}
                       for b, rule in zip(self.world.vessels, self.world.vessel_rules, strict=True)]
        out: dict[str, Any] = {
            "usv": {"x_m": usv.x_m, "y_m": usv.y_m, "psi_rad": usv.psi_rad, "u_m_s": usv.u_m_s},
            "target": {"x_m": target.x_m, "y_m": target.y_m, "psi_rad": target.psi_rad},
        }
        if vessels:
            out["vessels"] = vessels
        return out

    def obstacles(self) -> list[dict[str, Any]]:
        """The static obstacles (they never move): kind, circles ``[x, y, r]`` and polygons
        ``[[x, y], ...]`` in world metres, JSON-able; empty without any."""
        return list(self._obstacles)

    def truth_box(self) -> Box | None:
        """The target's ground-truth box now (the ``oracle`` tracker reads it)."""
        return self._ground_truth()[0]

    def _ground_truth(self) -> tuple[Box | None, Any]:
        """``world.ground_truth_box()``, projected once per instant of sim time."""
        with self.lock:
            t_s = self.world.t_s
            if self._truth_at is None or self._truth_at[0] != t_s:
                self._truth_at = (t_s, self.world.ground_truth_box())
            return self._truth_at[1]

    def reset(self, seed: int | None = None) -> None:
        with self.lock:
            self.world.reset(seed)
            self._obstacles = [o.as_dict() for o in self.world.obstacles]

    def environment(self) -> dict[str, Any]:
        with self.lock:
            return self.world.environment()

    def set_environment(self, **changes: Any) -> dict[str, Any]:
        with self.lock:
            self.world.set_environment(**changes)
            return self.world.environment()


__all__ = ["SimBackend"]
