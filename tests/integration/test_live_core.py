"""The live core stepped on the simulator's clock, exactly as trials run it (no threads, no sleeps).

Each test drives the real perception, loss verdict, guidance, controller, mixer, supervisor and
actuator; only the tracker is wrapped where a fault must be injected at its edge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from usvdash.config import load_settings
from usvdash.control.supervisor import SupervisorError
from usvdash.live import LiveLoop, build_backend
from usvdash.pipeline.guidance import pixel_bearing
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.types import Box, TrackResult, wrap_angle

OP = "operator"


def _sim_loop(**overrides: Any) -> tuple[LiveLoop, Any]:
    settings = load_settings(**{"api.enable_viser": False, "sim.sea.state": "calm", **overrides})
    backend: Any = build_backend(settings, render=False)
    tracker = SwitchableTracker("oracle", ground_truth=backend.truth_box)
    loop = LiveLoop(settings, backend=backend, clock=backend.now_s, tracker=tracker)
    loop.acquire_lease(OP)
    loop.control_link_opened(OP)
    return loop, backend


@dataclass
class Step:
    t_s: float
    mode: str
    left_n: float
    right_n: float
    psi_d: float | None
    verdict: str


def _run(loop: LiveLoop, duration_s: float, *, arm: bool = True) -> list[Step]:
    """Step the loop like a trial: perception when a frame is due, control every period."""
    dt = 1.0 / loop.settings.control.rate_hz
    steps: list[Step] = []
    for _ in range(int(round(duration_s / dt))):
        p = loop.perceive_once()
        if arm and p is not None and not loop.supervisor.armed and p.verdict == "tracking" \
                and not steps:
            loop.arm(OP)
        loop.heartbeat(OP)
        sp = loop.setpoint
        out = loop.control_once(dt)
        latest = loop._latest
        steps.append(Step(loop.backend.now_s(), out.decision.mode, out.thrust.left_n,
                          out.thrust.right_n, sp.psi_rad if sp else None,
                          latest.verdict if latest else "none"))
    return steps


class JumpsToSea:
    """Follows the real tracker, then jumps ``dx_px`` onto open sea and stays there, confidently."""

    def __init__(self, inner: Any, after_frames: int, dx_px: float, back_after_frames: int) -> None:
        self.inner, self.after, self.dx, self.back = inner, after_frames, dx_px, back_after_frames
        self.frames = 0
        self.spot: Box | None = None

    def init(self, frame: np.ndarray, box: Box) -> None:
        self.inner.init(frame, box)
        self.frames = 0

    def update(self, frame: np.ndarray) -> TrackResult:
        self.frames += 1
        real = self.inner.update(frame)
        if self.after <= self.frames < self.back and real.box is not None:
            if self.spot is None:
                b = real.box
                self.spot = Box(b.x + self.dx, b.y, b.w, b.h)
            return TrackResult(self.spot, 0.99, True)
        return real


def test_a_confident_jump_onto_the_sea_holds_within_coast_s_and_never_steers_there() -> None:
    loop, backend = _sim_loop()
    fps = loop.settings.sim.camera.fps
    jump = JumpsToSea(loop.tracker._tracker, after_frames=int(3 * fps), dx_px=-250.0,
                      back_after_frames=int(8 * fps))
    loop.tracker._tracker = jump
    loop.select_target(OP, backend.truth_box())
    steps = _run(loop, 12.0)
    coast_s, period = loop.settings.safety.coast_s, 1.0 / loop.settings.control.rate_hz
    assert steps[int(2.5 / period)].mode == "auto", "armed and following before the jump"
    lost = [s for s in steps if s.verdict == "lost"]
    assert lost, "the jump was not detected"
    t_jump = lost[0].t_s
    # where the false box points, in the world, at the jump
    k = backend.world.intrinsics
    assert jump.spot is not None
    psi_at_jump = next(s for s in steps if s.t_s >= t_jump).psi_d
    assert psi_at_jump is not None
    coast = [s for s in steps if t_jump <= s.t_s <= t_jump + coast_s - period]
    hold = [s for s in steps if t_jump + coast_s + 2 * period <= s.t_s < t_jump + 4.9]
    assert coast and all(s.mode in ("coast", "auto") for s in coast)
    assert all(s.mode == "hold" and s.left_n == 0.0 and s.right_n == 0.0 for s in hold), \
        {s.mode for s in hold}
    # while coasting, guidance steers on the prediction, never towards the false box
    false_bearing = pixel_bearing(jump.spot.center[0], jump.spot.center[1], k)
    true_bearing = pixel_bearing(jump.spot.center[0] + 250.0, jump.spot.center[1], k)
    assert abs(false_bearing - true_bearing) > 0.35
    for s in coast:
        assert s.psi_d is not None
        assert abs(wrap_angle(s.psi_d - psi_at_jump)) < 0.2, "coast heading moved to the false box"
    # the real target back in the tracker's box: confirmed, then the boat follows again
    resumed = [s for s in steps if s.t_s > 8.0 + 0.5 and s.mode == "auto"]
    assert resumed, "never resumed after the real target came back"
    assert loop.supervisor.holds >= 1 and loop.supervisor.losses >= 1


def test_manual_driving_stops_at_the_next_period_when_the_socket_closes() -> None:
    loop, _ = _sim_loop()
    loop.manual(OP, 0.6, 0.0)
    out = loop.control_once(0.02)
    assert out.thrust.left_n > 0 and out.decision.mode == "manual"
    loop.control_link_closed(OP)
    out = loop.control_once(0.02)
    assert out.thrust.left_n == 0.0 and out.thrust.right_n == 0.0


def test_teleop_and_autonomy_share_the_one_mixer_limits() -> None:
    loop, _ = _sim_loop(**{"safety.manual_thrust_scale_n": 50.0})
    loop.manual(OP, 1.0, 1.0)  # full surge and full yaw: the mixer keeps yaw authority
    out = loop.control_once(0.02)
    limits = loop.settings.vehicle.thrusters
    assert limits.min_n <= out.thrust.left_n <= limits.max_n
    assert limits.min_n <= out.thrust.right_n <= limits.max_n
    assert out.thrust.right_n > out.thrust.left_n  # positive yaw turns left


def test_a_pick_pending_when_the_target_is_cleared_is_dropped() -> None:
    loop, backend = _sim_loop()
    loop.select_target(OP, backend.truth_box())
    loop.clear_target(OP)  # before any frame applied the pick
    for _ in range(5):
        loop.perceive_once()
        loop.control_once(0.02)
    assert loop.status()["target_selected"] is False and loop.status()["track_state"] == "none"


def test_a_controller_switch_is_applied_exactly_once_and_never_lost() -> None:
    loop, _ = _sim_loop()
    loop.switch_controller(OP, "pid")
    loop.switch_controller(OP, "smc")  # the newest request wins
    assert loop.control.controller_name == "smc"
    loop.control_once(0.02)
    assert loop.control.controller_name == "smc"
    with pytest.raises(Exception, match="choose one of"):
        loop.switch_controller(OP, "bogus")
    assert loop.control.controller_name == "smc"


class ExplodingActuator:
    """An actuator whose link broke: ``send`` raises until ``fixed``."""

    def __init__(self) -> None:
        self.fixed = False
        self.stops = 0
        self.sent: list[Any] = []

    def send(self, thrust: Any) -> None:
        if not self.fixed:
            raise OSError("CAN bus off")
        self.sent.append(thrust)

    def stop(self) -> None:
        self.stops += 1


def test_an_actuator_that_raises_cannot_kill_the_control_period_and_the_fault_clears() -> None:
    overrides: dict[str, Any] = {"api.enable_viser": False, "sim.sea.state": "calm"}
    settings = load_settings(**overrides)
    actuator = ExplodingActuator()
    from usvdash.sim.backend import SimBackend

    backend = SimBackend(settings, render=False, actuator=actuator)
    loop = LiveLoop(settings, backend=backend, clock=backend.now_s,
                    tracker=SwitchableTracker("oracle", ground_truth=backend.truth_box))
    out = loop.control_once(0.02)
    assert any("CAN bus off" in f for f in out.faults) and actuator.stops >= 1
    assert out.thrust.left_n == 0.0
    actuator.fixed = True
    out = loop.control_once(0.02)
    assert not any("actuator" in f for f in out.faults), out.faults


def test_a_hardware_actuator_on_simulated_navigation_is_refused_unless_asked_by_name() -> None:
    overrides: dict[str, Any] = {"control.actuator": "can",
                                 "control.actuator_params": {"channel": "x", "interface": "virtual"}}
    settings = load_settings(**overrides)
    with pytest.raises(Exception, match="bench_test_links"):
        build_backend(settings)


def test_the_supervisor_refuses_arming_with_no_target() -> None:
    loop, _ = _sim_loop()
    with pytest.raises(SupervisorError, match="no target"):
        loop.arm(OP)
