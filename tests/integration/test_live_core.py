"""The live core stepped on the simulator's clock, exactly as trials run it (no threads, no sleeps).

Each test drives the real perception, loss verdict, guidance, controller, mixer, supervisor and
actuator; only the tracker is wrapped where a fault must be injected at its edge.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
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


def _sim_loop(*, tracker: str = "oracle", reaim: bool = True, **overrides: Any) -> tuple[LiveLoop, Any]:
    """The live loop on the simulator; ``tracker`` other than the oracle runs on rendered frames;
    ``reaim=False`` keeps the tracker where it is while lost (to test the other safeguards alone)."""
    settings = load_settings(**{"api.enable_viser": False, "sim.sea.state": "calm", **overrides})
    backend: Any = build_backend(settings, render=tracker != "oracle")
    switchable = (SwitchableTracker("oracle", ground_truth=backend.truth_box) if tracker == "oracle"
                  else SwitchableTracker(tracker))
    loop = LiveLoop(settings, backend=backend, clock=backend.now_s, tracker=switchable)
    loop.perception.params = replace(loop.perception.params, reaim=reaim)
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
        latest = loop.core.latest
        steps.append(Step(loop.backend.now_s(), out.decision.mode, out.thrust.left_n,
                          out.thrust.right_n, sp.psi_rad if sp else None,
                          latest.verdict if latest else "none"))
    return steps


class Wrapped:
    """A tracker wrapped to fail at its edge: ``bad`` turns the real result into a false one."""

    def __init__(self, inner: Any, after_frames: int) -> None:
        self.inner, self.after = inner, after_frames
        self.frames = 0

    def init(self, frame: np.ndarray, box: Box) -> None:
        self.inner.init(frame, box)
        self.frames = 0

    def update(self, frame: np.ndarray) -> TrackResult:
        self.frames += 1
        real = self.inner.update(frame)
        return self.bad(real) if self.frames > self.after and real.box is not None else real

    def bad(self, real: TrackResult) -> TrackResult:
        raise NotImplementedError


class JumpsToSea(Wrapped):
    """Follows the real tracker, then jumps ``dx_px`` onto open sea and stays there, confidently."""

    def __init__(self, inner: Any, after_frames: int, dx_px: float, back_after_frames: int) -> None:
        super().__init__(inner, after_frames - 1)
        self.dx, self.back = dx_px, back_after_frames
        self.spot: Box | None = None

    def bad(self, real: TrackResult) -> TrackResult:
        assert real.box is not None
        if self.frames < self.back:
            if self.spot is None:
                b = real.box
                self.spot = Box(b.x + self.dx, b.y, b.w, b.h)
            return TrackResult(self.spot, 0.99, True)
        return real


def _jump_to_sea(**overrides: Any) -> tuple[list[Step], LiveLoop, JumpsToSea, float, float]:
    """A confident 250 px jump onto open sea at 3 s, the real target back in the box at 8 s.

    Returns the steps, the loop, the jumping tracker, the time the loss was declared and the
    heading setpoint then. The tracker is not restarted on the LiDAR's track: the safeguards
    tested here are the coast, the hold and the range-sensor following on their own."""
    loop, backend = _sim_loop(reaim=False, **overrides)
    fps = loop.settings.sim.camera.fps
    jump = JumpsToSea(loop.tracker._tracker, after_frames=int(3 * fps), dx_px=-250.0,
                      back_after_frames=int(8 * fps))
    loop.tracker._tracker = jump
    loop.select_target(OP, backend.truth_box())
    steps = _run(loop, 12.0)
    period = 1.0 / loop.settings.control.rate_hz
    assert steps[int(2.5 / period)].mode == "auto", "armed and following before the jump"
    lost = [s for s in steps if s.verdict == "lost"]
    assert lost, "the jump was not detected"
    t_jump = lost[0].t_s
    assert jump.spot is not None
    # where the false box points, in the world, at the jump: well away from the target
    k = backend.world.intrinsics
    false_bearing = pixel_bearing(jump.spot.center[0], jump.spot.center[1], k)
    true_bearing = pixel_bearing(jump.spot.center[0] + 250.0, jump.spot.center[1], k)
    assert abs(false_bearing - true_bearing) > 0.35
    psi_at_jump = next(s for s in steps if s.t_s >= t_jump).psi_d
    assert psi_at_jump is not None
    # the real target back in the tracker's box: confirmed, then the boat follows again
    resumed = [s for s in steps if s.t_s > 8.0 + 0.5 and s.mode == "auto"]
    assert resumed, "never resumed after the real target came back"
    assert loop.supervisor.losses >= 1
    return steps, loop, jump, t_jump, psi_at_jump


def test_a_confident_jump_onto_the_sea_holds_within_coast_s_and_never_steers_there() -> None:
    """With the range sensor's track not allowed to steer: coast, then hold at zero."""
    steps, loop, _, t_jump, psi_at_jump = _jump_to_sea(**{"safety.range_follow_s": 0.0})
    coast_s, period = loop.settings.safety.coast_s, 1.0 / loop.settings.control.rate_hz
    coast = [s for s in steps if t_jump <= s.t_s <= t_jump + coast_s - period]
    hold = [s for s in steps if t_jump + coast_s + 2 * period <= s.t_s < t_jump + 4.9]
    assert coast and all(s.mode in ("coast", "auto") for s in coast)
    assert all(s.mode == "hold" and s.left_n == 0.0 and s.right_n == 0.0 for s in hold), \
        {s.mode for s in hold}
    # while coasting, guidance steers on the prediction, never towards the false box
    for s in coast:
        assert s.psi_d is not None
        assert abs(wrap_angle(s.psi_d - psi_at_jump)) < 0.2, "coast heading moved to the false box"
    assert loop.supervisor.holds >= 1


def test_a_confident_jump_onto_the_sea_follows_the_lidar_track_never_the_false_box() -> None:
    """With the default ``range_follow_s``: the LiDAR still tracks the target, so after the coast
    the boat follows that track (mode ``range``), steering at the target, never at the box."""
    steps, loop, _, t_jump, psi_at_jump = _jump_to_sea()
    back = [s for s in steps if t_jump <= s.t_s < 8.0]
    assert {s.mode for s in back} <= {"coast", "range", "auto"}
    assert any(s.mode == "range" for s in back), "the LiDAR's track did not take over"
    assert loop.supervisor.holds == 0
    for s in back:
        assert s.psi_d is not None
        assert abs(wrap_angle(s.psi_d - psi_at_jump)) < 0.2, "steered towards the false box"


class DriftsAway(Wrapped):
    """Follows the real tracker, then slides ``px_per_frame`` to the left of it (up to ``max_px``)
    and stays there, confidently: too smooth for the loss detector's jump test (a template tracker
    walking onto a wave next to the target)."""

    def __init__(self, inner: Any, after_frames: int, px_per_frame: float, max_px: float) -> None:
        super().__init__(inner, after_frames)
        self.rate, self.max_px = px_per_frame, max_px

    def bad(self, real: TrackResult) -> TrackResult:
        assert real.box is not None
        b = real.box
        dx = min(self.max_px, self.rate * (self.frames - self.after))
        return TrackResult(Box(b.x - dx, b.y, b.w, b.h), 0.99, True)


def test_a_box_that_slides_off_the_lidar_track_of_the_target_is_lost() -> None:
    loop, backend = _sim_loop(reaim=False)  # the check alone: a restart would put the box back
    fps = loop.settings.sim.camera.fps
    loop.tracker._tracker = DriftsAway(loop.tracker._tracker, after_frames=int(3 * fps), px_per_frame=4.0,
                                      max_px=200.0)
    loop.select_target(OP, backend.truth_box())
    reasons: list[str | None] = []
    verdicts: list[str] = []
    modes: list[str] = []
    dt = 1.0 / loop.settings.control.rate_hz
    lost_px: float | None = None
    for _ in range(int(22.0 / dt)):
        p = loop.perceive_once()
        if p is not None:
            if not loop.supervisor.armed and p.verdict == "tracking":
                loop.arm(OP)
            if p.verdict == "lost" and lost_px is None and p.track is not None and p.track.box is not None:
                truth = backend.truth_box()
                lost_px = truth.center[0] - p.track.box.center[0] if truth is not None else None
            reasons.append(p.reason)
            verdicts.append(p.verdict)
        loop.heartbeat(OP)
        modes.append(loop.control_once(dt).decision.mode)
    assert "the box is off the LiDAR's track of the target" in reasons
    # lost once the box was about the gate (0.2 rad, ~110 px) plus the hull's width off the target
    assert lost_px is not None and 100.0 < lost_px < 200.0
    assert loop.supervisor.losses >= 1
    # guidance starts again from the LiDAR's track (the box had dragged its filter along) and follows it;
    # the box, still 200 px (0.35 rad) off that track, is never taken back, though after 5 s it lies
    # within the re-acquisition gate of the filter's bearing: the supervisor's bound holds, a hold
    # range_follow_s (15 s) after the loss
    assert "range" in modes[modes.index("auto"):]
    first_lost = verdicts.index("lost")
    assert set(verdicts[first_lost:]) == {"lost"}
    assert modes[-1] == "hold" and loop.supervisor.holds == 1
    est = loop.perception.guidance.filter.estimate(backend.now_s())
    truth = backend.truth_box()
    assert est is not None and truth is not None
    k = backend.world.intrinsics
    nav = backend.nav.read(backend.now_s())
    true_world = nav.psi_rad + pixel_bearing(truth.center[0], truth.center[1], k)
    assert abs(wrap_angle(est.bearing_world_rad - true_world)) < 0.1


class StuckUntilRestarted(JumpsToSea):
    """Jumps onto the sea like ``JumpsToSea`` and stays there until the tracker is initialised again;
    from then on it is the real tracker (a template tracker's search window stuck on the sea)."""

    def init(self, frame: np.ndarray, box: Box) -> None:
        super().init(frame, box)
        if self.spot is not None:
            self.after = 10**9


def test_a_real_tracker_stuck_on_the_sea_is_restarted_on_the_lidar_track_and_follows_again() -> None:
    """NanoTrack on rendered frames; at 3 s its box jumps 250 px onto open sea and stays there,
    confidently. The loss is declared, the tracker is restarted where the LiDAR's track of the target
    lies in the frame, and NanoTrack locks on the real boat from that box: the camera confirms the
    target within 1 s of the restart, the boat follows it again and never holds or steers at the sea."""
    loop, backend = _sim_loop(tracker="nanotrack")
    fps = loop.settings.sim.camera.fps
    jump = StuckUntilRestarted(loop.tracker._tracker, after_frames=int(3 * fps), dx_px=-250.0,
                               back_after_frames=10**9)
    loop.tracker._tracker = jump
    loop.select_target(OP, backend.truth_box())
    dt = 1.0 / loop.settings.control.rate_hz
    frames: list[tuple[float, str, float]] = []  # (time, verdict, IoU with the truth)
    first_reaim: float | None = None
    psi_d: list[tuple[float, float]] = []
    for _ in range(int(10.0 / dt)):
        p = loop.perceive_once()
        if p is not None:
            if not loop.supervisor.armed and p.verdict == "tracking":
                loop.arm(OP)
            truth = backend.truth_box()
            box = p.track.box if p.track is not None else None
            frames.append((p.stamp_s, p.verdict, box.iou(truth) if box is not None and truth is not None else 0.0))
            if first_reaim is None and loop.perception.reaims:
                first_reaim = p.stamp_s
        loop.heartbeat(OP)
        sp = loop.setpoint
        out = loop.control_once(dt)
        assert out.decision.mode != "hold", f"held at {backend.now_s():.2f} s"
        if sp is not None:
            psi_d.append((backend.now_s(), sp.psi_rad))
    lost = [t for t, v, _ in frames if v == "lost"]
    assert lost and jump.spot is not None, "the jump was not detected"
    assert first_reaim is not None and first_reaim - lost[0] < 1.0
    back = [t for t, v, iou in frames if t > first_reaim and v == "tracking" and iou > 0.5]
    assert back and back[0] - first_reaim < 1.0, "not confirmed on the boat within 1 s of the restart"
    assert all(iou > 0.5 for t, _, iou in frames if t > back[0]), "lost the boat again"
    assert loop.supervisor.holds == 0 and loop.perception.reaims <= 2
    k = backend.world.intrinsics
    sea = pixel_bearing(jump.spot.center[0], jump.spot.center[1], k)
    boat = pixel_bearing(jump.spot.center[0] + 250.0, jump.spot.center[1], k)
    assert abs(sea - boat) > 0.35
    at_jump = next(v for t, v in psi_d if t >= lost[0])
    assert all(abs(wrap_angle(v - at_jump)) < 0.2 for t, v in psi_d if lost[0] <= t <= back[0])


class RaisesOnRestart(JumpsToSea):
    """Jumps onto the sea like ``JumpsToSea``; initialising it again after that raises."""

    def init(self, frame: np.ndarray, box: Box) -> None:
        if self.spot is not None:
            raise RuntimeError("restart refused")
        super().init(frame, box)


def test_a_tracker_that_raises_when_restarted_disarms_with_zero_thrust() -> None:
    loop, backend = _sim_loop()
    fps = loop.settings.sim.camera.fps
    loop.tracker._tracker = RaisesOnRestart(loop.tracker._tracker, after_frames=int(2 * fps), dx_px=-250.0,
                                            back_after_frames=10**9)
    loop.select_target(OP, backend.truth_box())
    steps = _run(loop, 4.0)
    assert steps[int(1.5 * loop.settings.control.rate_hz)].mode == "auto", "armed before the jump"
    assert not loop.supervisor.armed
    assert "restart refused" in loop.status()["fault"]
    after = [s for s in steps if s.t_s > 2.2]
    assert after and all(s.left_n == 0.0 and s.right_n == 0.0 for s in after[2:])


class ReturnsBroken(Wrapped):
    """Follows the real tracker, then returns ``box`` with ``score`` (a broken tracker's answer)."""

    def __init__(self, inner: Any, after_frames: int, box: Box, score: float) -> None:
        super().__init__(inner, after_frames)
        self.box, self.score = box, score

    def bad(self, real: TrackResult) -> TrackResult:
        return TrackResult(self.box, self.score, True)


@pytest.mark.parametrize(("box", "score"), [
    (Box(float("nan"), 200.0, 40.0, 30.0), 0.9),
    (Box(300.0, 200.0, float("inf"), 30.0), 0.9),
    (Box(300.0, 200.0, 0.0, 30.0), 0.9),
    (Box(300.0, 200.0, 40.0, 30.0), float("nan")),
], ids=["nan-x", "inf-w", "zero-w", "nan-score"])
def test_a_tracker_returning_a_broken_box_is_a_fault_with_zero_thrust_at_once(box: Box, score: float) -> None:
    """Issue 27 item 5: not a lost target that coasts: disarmed, zero thrust from the next period."""
    loop, backend = _sim_loop()
    fps = loop.settings.sim.camera.fps
    loop.tracker._tracker = ReturnsBroken(loop.tracker._tracker, after_frames=int(2 * fps), box=box, score=score)
    loop.select_target(OP, backend.truth_box())
    steps = _run(loop, 4.0)
    assert steps[int(1.5 * loop.settings.control.rate_hz)].mode == "auto", "armed before the fault"
    t_bad = 2.0 + 1.0 / fps  # the first broken answer comes on the frame after 2 s
    period = 1.0 / loop.settings.control.rate_hz
    after = [s for s in steps if s.t_s > t_bad + 1.0 / fps + period]
    assert after and all(s.left_n == 0.0 and s.right_n == 0.0 for s in after), \
        [(s.t_s, s.mode, s.left_n) for s in after if s.left_n or s.right_n][:3]
    assert not any(s.mode in ("coast", "range") for s in after), "a broken tracker must not coast"
    assert not loop.supervisor.armed
    fault = loop.status()["fault"]
    assert fault is not None and "broken tracker" in fault and "tracker" in fault


def test_manual_driving_stops_at_the_next_period_when_the_socket_closes() -> None:
    loop, _ = _sim_loop()
    loop.manual(OP, 0.6, 0.0)
    out = loop.control_once(0.02)
    assert out.thrust.left_n > 0 and out.decision.mode == "manual"
    loop.control_link_closed(OP)
    out = loop.control_once(0.02)
    assert out.thrust.left_n == 0.0 and out.thrust.right_n == 0.0


def test_teleop_and_autonomy_share_the_one_mixer_limits() -> None:
    overrides: dict[str, Any] = {"safety.manual_thrust_scale_n": 50.0}
    loop, _ = _sim_loop(**overrides)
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
