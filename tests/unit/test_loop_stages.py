"""The loop's stages, one by one and as a line, on a fake world and a hand-stepped clock.

No thread, no sleep, no server: each test moves the clock itself, so what it checks is the order
of events, never the machine's speed.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
import pytest

from tests.unit.loop_fakes import TARGET, FakeWorld, armed, fake_loop
from usvdash.control.supervisor import SupervisorError
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.loop.avoid import AvoidStage
from usvdash.loop.health import target_estimate_m, tracking_health
from usvdash.loop.publish import FramePublisher, period_telemetry
from usvdash.loop.sense import Sense
from usvdash.operator import OPERATOR_COMMANDS, OPERATOR_QUERIES, OperatorInterface
from usvdash.pipeline.avoidance import Avoidance
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.types import NavState, Setpoint, Thrust, TrackResult

DT_S = 0.02


# ---------------------------------------------------------------------- sense
def test_sense_reads_navigation_once_per_stamp() -> None:
    world = FakeWorld()
    sense = Sense(world, wall_clock=lambda: 123.0)
    assert sense.frame() is None and world.sensors.reads == 0  # no frame: nothing read
    world.camera.put(0.0)
    sensed = sense.frame()
    assert sensed is not None and sensed.stamp_s == 0.0 and sensed.shown_wall_s == 123.0
    period = sense.period()  # the control period at the frame's stamp sees the same sample
    assert period.nav is sensed.nav and world.sensors.reads == 1
    world.t_s = DT_S
    assert sense.period().nav is not sensed.nav and world.sensors.reads == 2


def test_sense_turns_a_broken_navigation_driver_into_a_fault() -> None:
    world = FakeWorld()
    world.sensors.broken = "serial port gone"
    period = Sense(world).period()
    assert period.nav is None and period.fault == "navigation: serial port gone"


def test_sense_hands_the_tracker_the_recorded_pixels() -> None:
    world = FakeWorld()
    world.camera.put(0.0)
    sensed = Sense(world).frame(recorded_jpeg_quality=80)
    assert sensed is not None and sensed.jpeg is not None and sensed.jpeg[:2] == b"\xff\xd8"
    assert sensed.frame.image.shape == (240, 320, 3)


# ---------------------------------------------------------------------- avoid
def test_avoid_off_passes_the_setpoint_and_knows_no_fix() -> None:
    stage = AvoidStage(None, clearance_m=2.0)
    setpoint = Setpoint(psi_rad=0.3, u_m_s=1.0)
    out = stage.step(NavState(t_s=0.0, psi_rad=0.0), None, setpoint, 0.0)
    assert out.setpoint == setpoint and not out.ran and out.fault is None
    assert stage.fixes().target is None and stage.fixes().detour is None and stage.events == []


class _BrokenAvoidance:
    target_range_fix = None
    detour_fix = None
    events: list[tuple[float, str]] = []

    def update(self, *args: Any) -> Any:
        raise ValueError("bad cluster")


def test_a_failing_avoidance_holds_and_says_why() -> None:
    stage = AvoidStage(cast(Avoidance, _BrokenAvoidance()), clearance_m=2.0)
    scan_nav = NavState(t_s=0.0, psi_rad=0.0, scan=cast(Any, object()))
    out = stage.step(scan_nav, None, Setpoint(psi_rad=0.0, u_m_s=1.0), 0.0)
    assert out.ran and out.setpoint is None and out.fault == "avoidance: bad cluster"
    no_scan = stage.step(NavState(t_s=0.0, psi_rad=0.0), None, Setpoint(psi_rad=0.0, u_m_s=1.0), 0.0)
    assert not no_scan.ran and no_scan.setpoint is not None  # without a sweep there is nothing to avoid


# ---------------------------------------------------------------------- health
def test_health_ages_the_newest_frame_to_the_period() -> None:
    assert tracking_health(None, 5.0, None, 0.0).verdict == "none"
    loop, world = fake_loop()
    armed(loop, world)
    latest = loop.core.latest
    assert latest is not None and latest.verdict == "tracking"
    later = tracking_health(latest, latest.stamp_s + 0.5, None, 10.0)
    assert later.frame_age_s == pytest.approx(0.5) and later.lost_for_s == 0.0 and later.camera_hz == 10.0


def test_target_estimate_is_range_and_bearing_from_the_boat() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    latest = loop.core.latest
    assert latest is not None
    g = latest.guidance
    assert g.range_m is not None and g.bearing_rad is not None
    nav = NavState(t_s=0.0, psi_rad=math.pi / 2, x_m=1.0, y_m=2.0)
    x, y = cast(tuple[float, float], target_estimate_m(nav, latest))
    a = math.pi / 2 + g.bearing_rad
    assert (x, y) == pytest.approx((1.0 + g.range_m * math.cos(a), 2.0 + g.range_m * math.sin(a)))
    assert target_estimate_m(NavState(t_s=0.0, psi_rad=0.0), latest) is None  # no position: no estimate


# ---------------------------------------------------------------------- publish
def test_the_frame_publisher_puts_video_meta_and_raw_pixels_on_the_bus() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    bus = TelemetryBus()
    latest = loop.core.latest
    assert latest is not None
    message = FramePublisher(bus, 80).publish(np.zeros((240, 320, 3), np.uint8), latest, 1.0, None)
    seen = {topic: bus.latest(topic) for topic in ("video", "frame_meta", "camera_frame")}
    assert seen["video"] == message and seen["frame_meta"]["box"] == list(TARGET.as_tuple())
    assert seen["frame_meta"]["track_state"] == "tracking" and seen["camera_frame"].seq == latest.seq


def test_telemetry_on_real_devices_takes_the_boats_pose_from_navigation() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    out = loop.control_once(DT_S)
    nav = NavState(t_s=0.0, psi_rad=0.25, u_m_s=1.5, x_m=3.0, y_m=4.0)
    t = period_telemetry(9.0, out, nav, loop.core.latest, loop.core.stages.avoid, None, None)
    assert t["t_s"] == 9.0 and t["usv"] == {"x_m": 3.0, "y_m": 4.0, "psi_rad": 0.25, "u_m_s": 1.5}
    assert t["target"] is None and t["thrust_left_n"] == out.thrust.left_n and t["mode"] == "auto"


# ---------------------------------------------------------------------- the line
def test_one_tick_reads_navigation_once_and_steps_the_world_once() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    reads, t0 = world.sensors.reads, world.t_s
    world.camera.put(world.t_s)
    assert loop.perceive_once() is not None
    loop.control_once(DT_S)
    assert world.sensors.reads == reads + 1 and world.t_s == pytest.approx(t0 + DT_S)


def test_thrust_is_zero_until_armed_and_follows_the_target_when_armed() -> None:
    loop, world = fake_loop()
    loop.control_once(DT_S)
    assert world.thrusters.sent[-1] == Thrust.zero()
    armed(loop, world)
    assert loop.status()["armed"] and world.thrusters.sent[-1].left_n > 0 and world.thrusters.sent[-1].right_n > 0


def test_a_stale_frame_zeroes_thrust_on_the_loops_clock() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    max_age_s = loop.settings.safety.max_frame_age_s
    for _ in range(math.ceil(max_age_s / DT_S) + 2):  # periods, no new frame
        loop.heartbeat("op")
        loop.control_once(DT_S)
    assert world.thrusters.sent[-1] == Thrust.zero()
    assert "stale" in (loop.status()["reason"] or "") + (loop.status()["fault"] or "")


def test_a_crashing_tracker_disarms_and_zeroes_thrust() -> None:
    loop, world = fake_loop()
    armed(loop, world)

    def crash(frame: np.ndarray) -> TrackResult:
        raise RuntimeError("simulated tracker crash")

    loop.tracker._tracker.update = crash  # type: ignore[method-assign]
    world.camera.put(world.t_s)
    loop.perceive_once()
    loop.control_once(DT_S)
    status = loop.status()
    assert not status["armed"] and "simulated tracker crash" in status["fault"]
    assert world.thrusters.sent[-1] == Thrust.zero()


def test_a_broken_navigation_driver_holds_and_the_loop_goes_on() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    world.sensors.broken = "DVL unplugged"
    out = loop.control_once(DT_S)
    assert out.thrust == Thrust.zero() and "navigation: DVL unplugged" in loop.faults
    world.sensors.broken = None
    loop.heartbeat("op")
    loop.control_once(DT_S)
    assert not any(f.startswith("navigation: DVL") for f in loop.faults)  # the fault clears with its cause


# ---------------------------------------------------------------------- the operator's commands
def test_only_the_lease_holder_steers_and_the_estop_is_open_to_all() -> None:
    loop, world = fake_loop()
    armed(loop, world, client="op")
    with pytest.raises(SupervisorError):
        loop.select_target("other", TARGET)
    with pytest.raises(SupervisorError):
        loop.switch_controller("other", "smc")
    stops = world.thrusters.stops
    loop.estop("other")  # zeroes now, not at the next period
    assert world.thrusters.stops == stops + 1 and loop.status()["estop"]
    loop.control_once(DT_S)
    assert world.thrusters.sent[-1] == Thrust.zero()


def test_commands_name_what_is_wrong() -> None:
    loop, world = fake_loop()
    with pytest.raises(UnknownNameError, match="tracker"):
        loop.switch_tracker("op", "no-such-tracker")
    with pytest.raises(ConfigError, match="no frame yet"):
        loop.select_point("op", 10.0, 10.0, 5.0)
    with pytest.raises(ConfigError, match="no simulator"):
        loop.environment()
    assert loop.frame_size() is None and loop.tracked_box() is None


def test_a_pick_is_tracked_from_the_next_frame_and_clearing_disarms() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    assert loop.tracked_box() == TARGET and loop.frame_size() == (320, 240)
    loop.clear_target("op")
    assert not loop.status()["armed"] and not loop.status()["target_selected"]
    world.camera.put(world.t_s)
    loop.perceive_once()
    assert loop.tracked_box() is None and loop.status()["track_state"] == "none"


def test_the_loop_implements_the_operator_interface() -> None:
    loop, _ = fake_loop()
    assert isinstance(loop, OperatorInterface)
    for name in (*OPERATOR_COMMANDS, *OPERATOR_QUERIES):
        assert callable(getattr(loop, name)), name


def test_stop_zeroes_thrust_and_closes_the_world() -> None:
    loop, world = fake_loop()
    armed(loop, world)
    stops = world.thrusters.stops
    loop.stop(timeout_s=0.5)  # no threads were started: nothing to join
    assert world.thrusters.stops > stops and world.closed
