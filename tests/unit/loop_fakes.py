"""Fakes for the loop's stage tests: a world on a hand-stepped clock, with counted reads.

Nothing here sleeps or starts a thread: the clock moves only when a control period advances it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from usvdash.config import Settings, load_settings
from usvdash.control.actuators.registry import Actuator
from usvdash.live import LiveLoop
from usvdash.pipeline.nav.base import NavSource
from usvdash.pipeline.sources.base import FrameSource, SourceBase
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.types import Box, CameraFrame, CameraIntrinsics, NavState, Thrust

WIDTH_PX, HEIGHT_PX = 320, 240
INTRINSICS = CameraIntrinsics.from_hfov(WIDTH_PX, HEIGHT_PX, 60.0)
TARGET = Box(150.0, 110.0, 20.0, 12.0)
"""The target's box on every frame: dead ahead (the image's centre)."""


def boat_image() -> np.ndarray:
    image = np.full((HEIGHT_PX, WIDTH_PX, 3), 90, np.uint8)
    x, y, w, h = (int(v) for v in TARGET.as_tuple())
    image[y:y + h, x:x + w] = 230
    return image


class FakeFrames(SourceBase):
    """A camera that has a new frame whenever the test puts one in."""

    def __init__(self) -> None:
        super().__init__()
        self.waiting: list[CameraFrame] = []

    def put(self, t_s: float, box: Box | None = TARGET) -> None:
        self.waiting.append(CameraFrame(boat_image(), t_s, INTRINSICS, gt_box=box))

    def read(self) -> CameraFrame | None:
        return self.waiting.pop(0) if self.waiting else None


class FakeNav:
    """Heading east at 1 m/s, the target 20 m dead ahead on the range sensor; counts reads."""

    def __init__(self) -> None:
        self.reads = 0
        self.broken: str | None = None

    def read(self, now_s: float) -> NavState:
        self.reads += 1
        if self.broken:
            raise OSError(self.broken)
        return NavState(t_s=now_s, psi_rad=0.0, u_m_s=1.0, x_m=0.0, y_m=0.0, range_m=20.0,
                        range_bearing_rad=0.0, ages_s=(("attitude", 0.0), ("speed", 0.0), ("range", 0.0)))

    def close(self) -> None:
        """Nothing to release."""


@dataclass
class FakeActuator:
    sent: list[Thrust] = field(default_factory=list)
    stops: int = 0

    def send(self, thrust: Thrust) -> None:
        self.sent.append(thrust)

    def stop(self) -> None:
        self.stops += 1


class FakeWorld:
    """Real devices as far as the loop can tell (not simulated), on a clock the test steps."""

    is_simulated = False

    def __init__(self) -> None:
        self.camera, self.sensors, self.thrusters = FakeFrames(), FakeNav(), FakeActuator()
        self.frames: FrameSource = self.camera  # the protocol's names, for the loop
        self.nav: NavSource = self.sensors
        self.actuator: Actuator = self.thrusters
        self.t_s = 0.0
        self.closed = False

    def now_s(self) -> float:
        return self.t_s

    def advance(self, thrust: Thrust, dt_s: float) -> None:
        self.t_s += dt_s

    def close(self) -> None:
        self.closed = True


def settings(**overrides: Any) -> Settings:
    return load_settings(**{"pipeline.tracker": "oracle", **overrides})


def fake_loop(**overrides: Any) -> tuple[LiveLoop, FakeWorld]:
    """A loop on a ``FakeWorld`` with the oracle tracker (it reports the frame's true box)."""
    world = FakeWorld()
    s = settings(**overrides)
    truth: list[Box | None] = [TARGET]
    tracker = SwitchableTracker("oracle", ground_truth=lambda: truth[0])
    loop = LiveLoop(s, backend=world, clock=world.now_s, tracker=tracker)
    return loop, world


def armed(loop: LiveLoop, world: FakeWorld, client: str = "op", periods: int = 10) -> None:
    """Take the lease, pick the target and arm, stepping frames and periods on the world's clock."""
    loop.acquire_lease(client)
    loop.control_link_opened(client)
    loop.select_target(client, TARGET)
    for i in range(periods):
        loop.heartbeat(client)
        world.camera.put(world.t_s)
        loop.perceive_once()
        loop.control_once(0.02)
        if i == periods // 2:
            loop.arm(client)
