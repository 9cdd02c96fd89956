"""The ``mavlink`` actuator in guided mode, and the autopilot's mode and arming (COMMAND_ACK)."""

from __future__ import annotations

import time

import pytest

from tests.waiting import until
from usvdash.config import VehicleSettings
from usvdash.control.actuators import make_actuator
from usvdash.control.actuators.autopilot import wanted_for
from usvdash.control.actuators.mavlink import MavlinkActuator, steady_rate
from usvdash.errors import ConfigError, ThrustWithheld
from usvdash.mavlink.rover import MAV_FRAME_BODY_NED, MODES, VELOCITY_YAW_RATE_MASK
from usvdash.types import Thrust

from .mavlink_peer import Peer


def test_wanted_autopilot_state_per_supervisor_mode() -> None:
    w = wanted_for("estop", "GUIDED")
    assert (w.mode, w.armed) == ("HOLD", False)
    for driving in ("auto", "coast", "manual", "stale"):
        w = wanted_for(driving, "GUIDED")
        assert (w.mode, w.armed) == ("GUIDED", True)
    for holding in ("hold", "idle"):
        w = wanted_for(holding, "GUIDED")
        assert (w.mode, w.armed) == ("HOLD", None)  # HOLD, arming left as it is
    assert wanted_for("auto", "MANUAL").mode == "MANUAL"


def test_guided_targets_are_body_velocity_and_yaw_rate() -> None:
    peer = Peer(heartbeat_hz=20.0)  # an autopilot that is there: thrust is not withheld
    act = make_actuator("mavlink", connection=peer.url, mode="guided", manage_modes=False,
                        vehicle=VehicleSettings(), expiry_s=0.3)
    assert isinstance(act, MavlinkActuator)
    try:
        peer.wait_known()
        until(lambda: act.link.count("HEARTBEAT") > 0)
        v = VehicleSettings()
        act.send(Thrust(10.0, 20.0))  # more on the right: forward and turning left
        u = steady_rate(30.0, v.surge_drag_lin_n_s_m, v.surge_drag_quad_n_s2_m2)
        r = steady_rate(10.0 * v.thruster_arm_m, v.yaw_drag_lin_n_m_s, v.yaw_drag_quad_n_m_s2)
        msg = peer.wait_message("SET_POSITION_TARGET_LOCAL_NED", lambda m: m.vx > 0.1)
        assert msg.coordinate_frame == MAV_FRAME_BODY_NED == 8
        assert msg.type_mask == VELOCITY_YAW_RATE_MASK == 1479
        assert (msg.target_system, msg.target_component) == (1, 1)
        assert msg.vx == pytest.approx(u, rel=1e-5) and msg.vy == 0.0
        assert msg.yaw_rate == pytest.approx(-r, rel=1e-5)  # left turn is negative in FRD
        assert r > 0 and u > 0
        # the steady state of the target holds the thrust that asked for it
        assert v.surge_drag_lin_n_s_m * u + v.surge_drag_quad_n_s2_m2 * u * u == pytest.approx(30.0)
        # targets are clipped; zero thrust stops; past expiry_s the resender sends zero
        assert act.targets_for(Thrust(50.0, 50.0))[0] <= act.max_speed_m_s
        assert act.targets_for(Thrust(float("nan"), 1.0)) == (0.0, 0.0)
        time.sleep(0.5)
        assert act.current_target == (0.0, 0.0)
        n = len(peer.messages("SET_POSITION_TARGET_LOCAL_NED"))
        time.sleep(0.2)
        assert len(peer.messages("SET_POSITION_TARGET_LOCAL_NED")) > n  # resent at 20 Hz
    finally:
        act.close()
        act.close()
        peer.close()


def test_modes_and_arming_follow_the_supervisor_with_acks() -> None:
    peer = Peer(heartbeat_hz=10.0)
    act = MavlinkActuator(peer.url, mode="guided", ack_timeout_s=1.0)
    mav = peer.mavlink
    try:
        peer.wait_known()
        peer.mode = "MANUAL"  # someone steers by RC: starting usvdash leaves that alone
        act.follow_supervisor("idle")
        time.sleep(0.5)
        assert peer.mode == "MANUAL" and not peer.messages("COMMAND_LONG")
        act.follow_supervisor("auto")
        until(lambda: peer.mode == "GUIDED" and peer.armed)
        modes = [m for m in peer.messages("COMMAND_LONG") if m.command == mav.MAV_CMD_DO_SET_MODE]
        assert modes and modes[0].param2 == MODES["GUIDED"] and modes[0].param1 == 1
        until(lambda: act.fault is None)
        act.follow_supervisor("hold")  # a supervisor hold: HOLD, still armed
        until(lambda: peer.mode == "HOLD")
        assert peer.armed
        act.follow_supervisor("auto")
        until(lambda: peer.mode == "GUIDED")
        act.follow_supervisor("estop")  # e-stop: disarmed, in HOLD
        until(lambda: not peer.armed and peer.mode == "HOLD")
        disarms = [m for m in peer.messages("COMMAND_LONG")
                   if m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM and m.param1 == 0]
        assert disarms
    finally:
        act.close()
        peer.close()


def test_a_refused_mode_change_is_a_fault_naming_the_mode_and_result() -> None:
    peer = Peer(heartbeat_hz=10.0, refuse_modes=("GUIDED",))
    act = MavlinkActuator(peer.url, mode="guided", ack_timeout_s=1.0)
    try:
        peer.wait_known()
        act.follow_supervisor("auto")
        fault = until(lambda: act.fault)
        assert fault == "autopilot refused GUIDED: MAV_RESULT_DENIED"
        assert peer.mode == "HOLD"
        act.follow_supervisor("idle")  # HOLD is wanted after idle_hold_s, and it is: fault cleared
        until(lambda: act.fault is None, 2.0 + 4.0)
    finally:
        act.close()
        peer.close()


def test_no_ack_times_out_into_a_fault() -> None:
    peer = Peer(heartbeat_hz=10.0, answer=False)
    act = MavlinkActuator(peer.url, mode="guided", ack_timeout_s=0.5)
    try:
        peer.wait_known()
        act.follow_supervisor("auto")
        fault = until(lambda: act.fault, 3.0)
        assert fault == "autopilot: no COMMAND_ACK for MAV_CMD_DO_SET_MODE within 0.5 s"
        sends = [m for m in peer.messages("COMMAND_LONG")]
        assert len(sends) >= 2 and sends[1].confirmation == 1  # resent, confirmation counting up
    finally:
        act.close()
        peer.close()


def test_bad_parameters_are_refused_by_name() -> None:
    with pytest.raises(ConfigError, match="actuator mavlink.mode must be 'guided' or 'rc_override', got 'auto'"):
        MavlinkActuator("udpout:127.0.0.1:9", mode="auto")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="actuator mavlink.max_speed_m_s must be > 0, got 0"):
        MavlinkActuator("udpout:127.0.0.1:9", max_speed_m_s=0)
    with pytest.raises(ConfigError, match=r"set by the loop|vehicle"):
        from usvdash.control.actuators.registry import ACTUATORS
        ACTUATORS.validate("mavlink", {"vehicle": {}})


def test_a_refused_arming_shows_the_autopilots_reasons_and_no_thrust_goes_out() -> None:
    """Rover refuses arming with MAV_RESULT_FAILED, the reason only in a STATUSTEXT: the fault
    says it, and thrust asked meanwhile is withheld (zero sent, ThrustWithheld raised)."""
    peer = Peer(heartbeat_hz=20.0, arm_refusal="PreArm: AHRS: waiting for home")
    act = MavlinkActuator(peer.url, mode="guided", ack_timeout_s=1.0)
    try:
        peer.wait_known()
        act.follow_supervisor("manual")
        fault = until(lambda: (f := act.fault) and "arm" in f and f)
        assert fault == "waiting for the autopilot to arm: PreArm: AHRS: waiting for home (MAV_RESULT_FAILED)"
        with pytest.raises(ThrustWithheld, match="until the autopilot is armed in GUIDED"):
            act.send(Thrust(12.5, 12.5))
        assert act.current_target == (0.0, 0.0)
        act.send(Thrust.zero())  # zero is no fault
        peer.arm_refusal = None
        until(lambda: peer.armed and act.fault is None, 6.0)
        act.send(Thrust(12.5, 12.5))
        assert act.current_target[0] > 0.1
    finally:
        act.close()
        peer.close()


def test_key_presses_and_releases_are_not_mode_changes() -> None:
    """Driving by hand: manual -> idle -> manual within idle_hold_s keeps GUIDED; idle for
    longer gives HOLD."""
    peer = Peer(heartbeat_hz=20.0)
    act = MavlinkActuator(peer.url, mode="guided", ack_timeout_s=1.0, idle_hold_s=1.0)
    mav = peer.mavlink
    try:
        peer.wait_known()
        act.follow_supervisor("manual")
        until(lambda: peer.mode == "GUIDED" and peer.armed)
        for _ in range(4):  # press and release, 0.3 s each
            act.follow_supervisor("idle")
            time.sleep(0.3)
            act.follow_supervisor("manual")
            time.sleep(0.3)
        modes = [m for m in peer.messages("COMMAND_LONG") if m.command == mav.MAV_CMD_DO_SET_MODE]
        assert len(modes) == 1 and peer.mode == "GUIDED"
        act.follow_supervisor("idle")
        until(lambda: peer.mode == "HOLD", 3.0)
    finally:
        act.close()
        peer.close()


def test_a_silent_link_withholds_manual_thrust() -> None:
    peer = Peer()  # silent at first
    act = MavlinkActuator(peer.url, mode="guided", manage_modes=False, link_timeout_s=0.3)
    try:
        with pytest.raises(ThrustWithheld, match="no message from the autopilot yet"):
            act.send(Thrust(10.0, 10.0))
        peer.wait_known()
        peer._hb_period = 0.05  # heartbeats at 20 Hz
        until(lambda: act.link.count("HEARTBEAT") >= 5)
        act.send(Thrust(10.0, 10.0))
        assert act.current_target[0] > 0.1
        peer._hb_period = 0.0  # the autopilot freezes
        time.sleep(0.45)
        with pytest.raises(ThrustWithheld, match=r"nothing from the autopilot for 0\.\d+ s \(link lost\)"):
            act.send(Thrust(10.0, 10.0))
        assert act.current_target == (0.0, 0.0)
    finally:
        act.close()
        peer.close()
