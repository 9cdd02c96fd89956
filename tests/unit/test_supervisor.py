"""The supervisor facade: timeouts on a fake clock (no sleeps), the hold latch, stalls, faults,
links, the lease rules, the e-stop latch, and the thread-safety of its lock.

Every behaviour tests/unit/test_safety.py checks on the old ``Safety`` is checked here on the
new package too.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from usvdash.config import SafetySettings, Settings, load_settings
from usvdash.control.mixer import Mixer
from usvdash.control.supervisor import (
    NO_TARGET,
    Supervisor,
    SupervisorError,
    ThrustLimits,
    TrackingHealth,
)
from usvdash.errors import ConfigError
from usvdash.types import Thrust

AUTO = Thrust(30.0, 20.0)
ZERO = Thrust.zero()
MIXER = Mixer(-25.0, 50.0)
OK = TrackingHealth(verdict="tracking", frame_age_s=0.05, confirmed_frames=10, camera_hz=30.0)


class FakeClock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> None:
        self.t_s += dt_s


@pytest.fixture()
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture()
def sup(clock: FakeClock) -> Supervisor:
    return Supervisor(SafetySettings(), ThrustLimits(-25.0, 50.0), clock=clock)


def lease(sup: Supervisor, client: str = "op1") -> Supervisor:
    sup.acquire_lease(client)
    sup.link_opened(client)
    return sup


def armed(sup: Supervisor, client: str = "op1") -> Supervisor:
    lease(sup, client)
    sup.heartbeat(client)
    sup.arm(client, target_selected=True, verdict="tracking")
    return sup


def step(sup: Supervisor, auto: Thrust | None = AUTO, health: TrackingHealth = OK) -> Thrust:
    return sup.step(auto, health, MIXER).thrust


def texts(sup: Supervisor) -> list[str]:
    return [text for _, text in sup.events]


# ---------------------------------------------------------------------- arming and idle
def test_zero_thrust_unless_armed_or_manual(sup: Supervisor) -> None:
    assert sup.mode == "idle"
    assert step(sup) == ZERO
    lease(sup)
    sup.heartbeat("op1")
    assert step(sup) == ZERO  # lease and heartbeat alone do not enable thrust
    sup.arm("op1", target_selected=True, verdict="tracking")
    assert step(sup) == AUTO and sup.mode == "auto"  # type: ignore[comparison-overlap]  # narrowed before arm()
    assert sup.last_decision.reason == ""
    sup.disarm()
    assert step(sup) == ZERO and sup.mode == "idle"
    assert "armed by 'op1'" in texts(sup) and "disarmed by an operator" in texts(sup)


@pytest.mark.parametrize(
    ("setup", "kwargs", "reason", "match"),
    [
        ("estop", {}, "estop", "e-stop is latched"),
        ("no_lease", {}, "no_lease", "does not hold the control lease"),
        ("stale", {}, "no_heartbeat", "no heartbeat in the last 0.5 s"),
        ("ok", {"target_selected": False}, "no_target", "no target selected"),
        ("ok", {"verdict": "doubtful"}, "tracker_unhealthy", "verdict 'doubtful'"),
        ("ok", {"verdict": "lost"}, "tracker_unhealthy", "tracker is not healthy"),
        ("ok", {"verdict": "none"}, "tracker_unhealthy", "tracker is not healthy"),
    ],
)
def test_arming_refused_with_each_reason(
    sup: Supervisor, clock: FakeClock, setup: str, kwargs: dict[str, object], reason: str, match: str
) -> None:
    if setup != "no_lease":
        lease(sup)
    if setup == "estop":
        sup.estop("op2")
    if setup == "stale":
        clock.advance(0.6)
    args: dict[str, object] = {"target_selected": True, "verdict": "tracking"} | kwargs
    with pytest.raises(SupervisorError, match=match) as exc:
        sup.arm("op1", **args)  # type: ignore[arg-type]
    assert exc.value.reason == reason
    assert not sup.armed
    assert step(sup) == ZERO


def test_arm_rejects_an_unknown_verdict(sup: Supervisor) -> None:
    lease(sup)
    with pytest.raises(ValueError, match="verdict must be one of"):
        sup.arm("op1", target_selected=True, verdict="fine")


def test_clearing_the_target_while_armed_disarms(sup: Supervisor) -> None:
    armed(sup)
    assert step(sup, health=NO_TARGET) == ZERO
    assert not sup.armed and "target cleared: disarmed" in texts(sup)


# ---------------------------------------------------------------------- heartbeat and link
def test_heartbeat_timeouts_zero_then_disarm_and_release(sup: Supervisor, clock: FakeClock) -> None:
    armed(sup)
    clock.advance(0.49)
    assert step(sup) == AUTO
    clock.advance(0.02)  # 0.51 s without a heartbeat
    assert step(sup) == ZERO
    assert "no heartbeat" in sup.last_decision.reason
    assert sup.armed and sup.lease_holder == "op1"
    sup.heartbeat("op1")  # link back before 5 s: thrust resumes, still armed
    assert step(sup) == AUTO
    clock.advance(4.9)
    assert step(sup) == ZERO and sup.armed
    clock.advance(0.2)  # 5.1 s
    assert step(sup) == ZERO
    assert not sup.armed
    assert sup.lease_holder is None and sup.link_age_s is None
    log = texts(sup)
    assert any("thrust zeroed" in t for t in log)
    assert "operator link restored" in log
    assert any("lease released" in t for t in log)


def test_only_lease_holder_heartbeats_count(sup: Supervisor, clock: FakeClock) -> None:
    armed(sup, "op1")
    clock.advance(0.4)
    assert sup.heartbeat("op2") is False
    clock.advance(0.2)
    assert step(sup) == ZERO
    assert sup.link_age_s == pytest.approx(0.6)


@pytest.mark.parametrize("driving", ["auto", "manual"])
def test_holder_link_closed_gives_zero_at_the_next_step(sup: Supervisor, driving: str) -> None:
    armed(sup)
    if driving == "manual":
        sup.manual("op1", 1.0, 0.0)
    assert step(sup) != ZERO
    sup.link_closed("op1")
    decision = sup.step(AUTO, OK, MIXER)
    assert decision.thrust == ZERO and "control link is closed" in decision.reason
    assert "control link of 'op1' closed: thrust zeroed" in texts(sup)
    sup.link_opened("op1")
    sup.heartbeat("op1")
    if driving == "manual":
        assert sup.step(None, OK, MIXER).thrust == ZERO  # the old manual command was dropped
    else:
        assert step(sup) == AUTO  # still armed: autonomy resumes with the link


def test_a_second_link_keeps_the_holder_connected(sup: Supervisor) -> None:
    armed(sup)
    sup.link_opened("op1")
    sup.link_closed("op1")
    assert sup.holder_link_open and step(sup) == AUTO
    sup.link_closed("op2")  # someone else's socket: no effect
    assert step(sup) == AUTO


# ---------------------------------------------------------------------- manual
def test_manual_drives_without_arming_and_expires(sup: Supervisor, clock: FakeClock) -> None:
    lease(sup)
    sup.manual("op1", surge=1.0, yaw=0.0)
    out = step(sup, None, NO_TARGET)
    assert sup.mode == "manual"
    assert out.left_n == out.right_n == pytest.approx(sup.manual_thrust_scale_n)
    sup.manual("op1", surge=0.0, yaw=0.5)  # positive yaw turns left: T_R > T_L
    out = step(sup, None, NO_TARGET)
    assert out.right_n > 0 > out.left_n and out.right_n == pytest.approx(-out.left_n)
    clock.advance(0.51)
    sup.heartbeat("op1")
    assert step(sup, None, NO_TARGET) == ZERO
    assert sup.mode == "idle" and "manual command expired" in texts(sup)  # type: ignore[comparison-overlap]  # stale narrowing


def test_manual_overrides_auto_and_keeps_yaw_at_full_surge(sup: Supervisor) -> None:
    armed(sup)
    sup.manual("op1", surge=1.0, yaw=1.0)
    out = step(sup)
    assert out != AUTO
    assert out.right_n == pytest.approx(sup.manual_thrust_scale_n)
    assert out.left_n == pytest.approx(0.0)


def test_manual_goes_through_the_given_mixer(sup: Supervisor) -> None:
    lease(sup)
    sup.manual("op1", surge=1.0, yaw=0.0)
    out = sup.step(None, NO_TARGET, Mixer(-5.0, 10.0)).thrust
    assert out == Thrust(10.0, 10.0)  # that mixer's limits, not the gate's


def test_manual_scale_is_settable_and_validated(clock: FakeClock) -> None:
    sup = lease(Supervisor(clock=clock))
    sup.manual_thrust_scale_n = 10.0
    sup.manual("op1", surge=-0.5, yaw=0.0)
    assert step(sup, None, NO_TARGET) == Thrust(-5.0, -5.0)
    with pytest.raises(ValueError, match="manual_thrust_scale_n must be in"):
        sup.manual_thrust_scale_n = 500.0
    small = Supervisor(limits=ThrustLimits(-10.0, 10.0), clock=clock)
    assert small.manual_thrust_scale_n == 10.0  # the default fits the limits


@pytest.mark.parametrize(
    ("surge", "yaw", "field"),
    [(1.5, 0.0, "surge"), (0.0, -1.01, "yaw"), (math.nan, 0.0, "surge"), (0.0, math.inf, "yaw")],
)
def test_manual_validates_fields(sup: Supervisor, surge: float, yaw: float, field: str) -> None:
    lease(sup)
    with pytest.raises(ValueError, match=f"manual.{field} must be"):
        sup.manual("op1", surge=surge, yaw=yaw)
    assert step(sup, None, NO_TARGET) == ZERO


# ---------------------------------------------------------------------- lease rules
def test_non_holder_cannot_drive_arm_or_steer(sup: Supervisor) -> None:
    lease(sup)
    with pytest.raises(SupervisorError, match="cannot drive manually: client 'op2'") as exc:
        sup.manual("op2", surge=0.5, yaw=0.0)
    assert exc.value.reason == "no_lease"
    with pytest.raises(SupervisorError, match="does not hold the control lease"):
        sup.arm("op2", target_selected=True, verdict="tracking")
    for action in ("change the target", "select a tracker", "change the environment", "reset"):
        with pytest.raises(SupervisorError, match=f"cannot {action}") as exc:
            sup.require_lease("op2", action)
        assert exc.value.reason == "no_lease"
    sup.require_lease("op1", "change the target")
    assert step(sup) == ZERO


def test_lease_conflict_and_explicit_take_over(sup: Supervisor) -> None:
    armed(sup, "op1")
    with pytest.raises(SupervisorError, match="held by 'op1'") as exc:
        sup.acquire_lease("op2")
    assert exc.value.reason == "lease_held"
    assert sup.lease_holder == "op1" and sup.armed
    sup.acquire_lease("op2", take_over=True)
    assert sup.lease_holder == "op2"
    assert not sup.armed  # the new operator arms on purpose
    assert "'op2' took the lease over from 'op1' (disarmed)" in texts(sup)
    assert sup.release_lease("op1") is False  # not the holder: changes nothing
    assert sup.lease_holder == "op2"
    assert sup.release_lease("op2") is True
    assert sup.lease_holder is None


def test_release_lease_disarms(sup: Supervisor) -> None:
    armed(sup)
    sup.release_lease("op1")
    assert not sup.armed and step(sup) == ZERO
    assert "'op1' released the control lease (disarmed)" in texts(sup)


# ---------------------------------------------------------------------- e-stop
def test_estop_latched_from_a_non_holder_and_reset_needs_strict_confirm(
    sup: Supervisor, clock: FakeClock
) -> None:
    armed(sup)
    sup.manual("op1", surge=1.0, yaw=0.0)
    sup.estop("op2")  # any operator, lease or not
    assert sup.mode == "estop" and sup.estopped and not sup.armed  # at once, before a step
    assert step(sup) == ZERO
    assert "E-STOP by 'op2'" in texts(sup)
    with pytest.raises(SupervisorError, match="e-stop is latched") as exc:
        sup.manual("op1", surge=1.0, yaw=0.0)
    assert exc.value.reason == "estop"
    sup.heartbeat("op1")
    assert step(sup) == ZERO
    with pytest.raises(SupervisorError, match="e-stop is latched"):
        sup.arm("op1", target_selected=True, verdict="tracking")
    clock.advance(60.0)  # latched: time does not clear it
    step(sup)
    assert sup.estopped
    for bad in (False, 1, "true", None):
        with pytest.raises(SupervisorError, match="confirm") as exc:
            sup.reset_estop(confirm=bad)  # type: ignore[arg-type]
        assert exc.value.reason == "no_confirm"
    assert sup.estopped
    sup.reset_estop(confirm=True)
    assert not sup.estopped and not sup.armed
    assert step(sup) == ZERO and sup.mode == "idle"
    assert "e-stop reset (disarmed)" in texts(sup)


def test_the_loops_own_disarm_needs_no_lease(sup: Supervisor) -> None:
    armed(sup)
    sup.disarm("disarmed: target cleared")
    assert not sup.armed and step(sup) == ZERO


def test_only_the_holder_disarms_an_armed_boat_and_anyone_may_estop(sup: Supervisor) -> None:
    armed(sup)
    with pytest.raises(SupervisorError, match="cannot disarm the boat: client 'op2'") as exc:
        sup.disarm("disarmed by 'op2'", client_id="op2")
    assert exc.value.reason == "no_lease"
    assert sup.armed and step(sup) == AUTO
    sup.disarm("disarmed by 'op1'", client_id="op1")
    assert not sup.armed and step(sup) == ZERO
    sup.disarm("disarmed by 'op2'", client_id="op2")  # not armed: nothing to refuse
    armed(sup)
    sup.estop("op2")
    assert sup.estopped and step(sup) == ZERO


def test_only_the_holder_resets_the_estop_while_it_holds_the_lease(sup: Supervisor) -> None:
    lease(sup)
    sup.estop("op2")
    with pytest.raises(SupervisorError, match="cannot reset the e-stop: client 'op2'") as exc:
        sup.reset_estop(confirm=True, client_id="op2")
    assert exc.value.reason == "no_lease"
    assert sup.estopped and step(sup) == ZERO
    sup.reset_estop(confirm=True, client_id="op1")
    assert not sup.estopped and "e-stop reset by 'op1' (disarmed)" in texts(sup)
    sup.release_lease("op1")
    sup.estop("op2")
    sup.reset_estop(confirm=True, client_id="op2")  # nobody holds the lease: any operator may
    assert not sup.estopped and not sup.armed


def test_a_reset_with_no_latch_does_not_disarm_an_armed_boat(sup: Supervisor) -> None:
    armed(sup)
    with pytest.raises(SupervisorError) as exc:
        sup.reset_estop(confirm=True, client_id="op2")
    assert exc.value.reason == "no_lease"
    sup.reset_estop(confirm=True, client_id="op1")  # the holder, no latch: nothing changes
    assert sup.armed and step(sup) == AUTO
    assert not any(t.startswith("e-stop reset") for t in texts(sup))


# ---------------------------------------------------------------------- loss: coast, hold, resume
def lost(for_s: float) -> TrackingHealth:
    return dataclasses.replace(OK, verdict="lost", lost_for_s=for_s, confirmed_frames=0)


def tracking(confirmed: int) -> TrackingHealth:
    return dataclasses.replace(OK, confirmed_frames=confirmed)


def test_lost_coasts_then_holds_and_resumes_only_after_confirmed_frames(sup: Supervisor) -> None:
    armed(sup)
    assert step(sup) == AUTO
    coast = sup.step(AUTO, lost(0.5), MIXER)
    assert coast.thrust == AUTO and coast.mode == "coast"  # guidance coasts on the filter
    assert sup.losses == 1 and sup.holds == 0
    assert step(sup, health=lost(1.9)) == AUTO
    hold = sup.step(AUTO, lost(2.1), MIXER)
    assert hold.thrust == ZERO and hold.mode == "hold" and sup.holding
    assert sup.holds == 1 and sup.losses == 1
    # re-acquired, but not yet confirmed: still holding, whatever guidance asks for
    for n in (0, 1, 2):
        d = sup.step(AUTO, tracking(n), MIXER)
        assert d.thrust == ZERO and d.mode == "hold" and sup.holding
    assert sup.step(AUTO, dataclasses.replace(OK, verdict="doubtful"), MIXER).mode == "hold"
    d = sup.step(AUTO, tracking(3), MIXER)
    assert d.thrust == AUTO and d.mode == "auto" and not sup.holding
    assert sup.holds == 1  # still one hold, one loss
    log = texts(sup)
    assert "target lost" in log
    assert any(t.startswith("coasting: target lost") for t in log)
    assert any(t.startswith("hold started: target lost") for t in log)
    assert "hold ended: track confirmed over 3 frames" in log


def test_a_blind_detour_coasts_past_coast_s_then_holds_at_detour_coast_s(sup: Supervisor) -> None:
    armed(sup)
    step(sup)
    going_round = [dataclasses.replace(lost(t), detouring=True) for t in (0.5, 2.5, 9.9, 10.1)]
    modes = [sup.step(AUTO, h, MIXER) for h in going_round]
    assert [d.mode for d in modes] == ["coast", "coast", "coast", "hold"]
    assert [d.thrust for d in modes] == [AUTO, AUTO, AUTO, ZERO] and sup.holding
    log = texts(sup)
    assert sum(t.startswith("coasting: ") for t in log) == 2  # the plain coast, then the detour's
    assert any("going round an obstacle" in t and "(at most 10.0 s)" in t for t in log)
    assert any(t.startswith("hold started: target lost for 10.1 s (detour limit 10.0 s)") for t in log)


def test_a_new_loss_during_a_hold_keeps_holding(sup: Supervisor) -> None:
    armed(sup)
    step(sup, health=lost(3.0))
    assert sup.holding
    step(sup, health=tracking(1))
    assert step(sup, health=lost(0.1)) == ZERO  # no coasting out of a latched hold
    assert sup.losses == 2 and sup.holds == 1


def test_disarm_clears_the_hold_and_rearming_starts_fresh(sup: Supervisor) -> None:
    armed(sup)
    step(sup, health=lost(3.0))
    assert sup.holding
    sup.disarm()
    assert not sup.holding
    sup.arm("op1", target_selected=True, verdict="tracking")
    assert step(sup, health=tracking(1)) == AUTO  # the operator confirmed this target


# ---------------------------------------------------------------------- stale frames and faults
def stale(age_s: float | None) -> TrackingHealth:
    return dataclasses.replace(OK, frame_age_s=age_s)


def test_stale_frames_zero_at_once_fault_and_disarm_after_stall(
    sup: Supervisor, clock: FakeClock
) -> None:
    armed(sup)
    assert step(sup) == AUTO and sup.fault is None
    d = sup.step(AUTO, stale(0.6), MIXER)
    assert d.thrust == ZERO and d.stale and d.mode == "stale"
    assert sup.fault is not None and "camera frames are stale" in sup.fault
    for _ in range(29):  # 2.9 s more of stale frames: still armed, never a burst of thrust
        clock.advance(0.1)
        sup.heartbeat("op1")
        assert step(sup, health=stale(0.6 + (clock.t_s - 100.0))) == ZERO
    assert sup.armed
    clock.advance(0.11)  # just over stall_disarm_s
    sup.heartbeat("op1")
    assert step(sup, health=stale(4.0)) == ZERO
    assert not sup.armed
    assert sup.fault is not None and "stalled for more than 3.0 s: disarmed" in sup.fault
    assert "camera frames stale for more than 3.0 s: disarmed" in texts(sup)
    step(sup, health=stale(5.0))
    assert sup.fault is not None  # the cause is still there
    step(sup, health=OK)
    assert sup.fault is None  # fresh frames: the fault clears
    assert "fault cleared (frames)" in texts(sup)


def test_short_stale_spell_recovers_without_disarming(sup: Supervisor) -> None:
    armed(sup)
    assert step(sup, health=stale(None)) == ZERO
    assert sup.fault is not None
    assert step(sup) == AUTO and sup.armed and sup.fault is None


def test_stale_frames_while_disarmed_raise_no_fault(sup: Supervisor) -> None:
    lease(sup)
    step(sup, health=stale(9.0))
    assert sup.fault is None


def test_controller_fault_gives_zero_and_clears_when_finite_again(sup: Supervisor) -> None:
    armed(sup)
    for bad in (Thrust(math.nan, 10.0), Thrust(10.0, -math.inf)):
        assert step(sup, bad) == ZERO
        assert sup.fault is not None and "controller" in sup.fault
    assert step(sup, None) == ZERO  # no setpoint is not a fault
    assert sup.fault is None
    step(sup, Thrust(math.inf, 0.0))
    assert step(sup, AUTO) == AUTO and sup.fault is None
    assert step(sup, Thrust(1e6, -1e6)) == Thrust(50.0, -25.0)


def test_external_faults_show_and_clear(sup: Supervisor) -> None:
    sup.set_fault("actuator", "send failed: bus off")
    sup.set_fault("actuator", "send failed: bus off")  # same text: logged once
    assert sup.fault == "send failed: bus off"
    sup.set_fault("actuator", None)
    assert sup.fault is None
    assert texts(sup) == ["fault (actuator): send failed: bus off", "fault cleared (actuator)"]


# ---------------------------------------------------------------------- state for the API
def test_event_log_is_bounded(clock: FakeClock) -> None:
    sup = Supervisor(clock=clock, max_events=5)
    for i in range(20):
        sup.set_fault("x", f"fault {i}")
    assert len(sup.events) == 5 and sup.events[-1] == (100.0, "fault (x): fault 19")


def test_snapshot_reads_everything_at_once(sup: Supervisor) -> None:
    armed(sup)
    step(sup, health=lost(3.0))
    snap = sup.snapshot()
    assert snap.mode == "hold" and snap.holding and snap.armed and not snap.estopped
    assert snap.lease_holder == "op1" and snap.holder_link_open
    assert snap.thrust == ZERO and snap.holds == 1 and snap.losses == 1 and snap.fault is None
    assert snap.link_age_s == 0.0 and "coast limit" in snap.reason


# ---------------------------------------------------------------------- settings
def test_from_settings_uses_the_safety_section_and_thruster_limits(clock: FakeClock) -> None:
    cfg = load_settings(None, **{"safety.heartbeat_timeout_s": 0.3, "safety.resume_frames": 5})
    thrusters = cfg.vehicle.thrusters
    sup = Supervisor.from_settings(cfg.safety, thrusters.min_n, thrusters.max_n, clock)
    assert sup.settings.heartbeat_timeout_s == 0.3 and sup.settings.resume_frames == 5
    assert sup.limits == ThrustLimits(thrusters.min_n, thrusters.max_n)
    with pytest.raises(ConfigError, match=r"manual_thrust_scale_n must be in \(0, 20.0\] N"):
        Supervisor.from_settings(SafetySettings(manual_thrust_scale_n=30.0), -10.0, 20.0)
    with pytest.raises(ConfigError, match="max_n must be a finite number > 0"):
        Supervisor.from_settings(SafetySettings(), -10.0, 0.0)


def test_settings_defaults_and_section() -> None:
    safety = Settings().safety
    assert (safety.heartbeat_timeout_s, safety.disarm_timeout_s, safety.manual_timeout_s) == (
        0.5, 5.0, 0.5,
    )
    assert (safety.coast_s, safety.max_frame_age_s, safety.stall_disarm_s) == (2.0, 0.5, 3.0)
    assert safety.resume_frames == 3 and safety.manual_thrust_scale_n is None


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"heartbeat_timeout_s": -1.0}, "heartbeat_timeout_s"),
        ({"heartbeat_timeout_s": 1.0, "disarm_timeout_s": 0.5},
         r"safety.disarm_timeout_s \(0.5\) must be greater than safety.heartbeat_timeout_s"),
        ({"disarm_timeout_s": 0.5}, "must be greater than"),
        ({"stall_disarm_s": 0.2}, r"safety.stall_disarm_s \(0.2\) must be >= safety.max_frame_age_s"),
        ({"manual_timeout_s": 6.0}, r"safety.manual_timeout_s \(6.0\) must be <="),
        ({"resume_frames": 0}, "resume_frames"),
        ({"coast_s": math.inf}, "coast_s"),
        ({"manual_thrust_scale_n": 0.0}, "manual_thrust_scale_n"),
        ({"max_frame_age": 0.5}, "max_frame_age"),
    ],
)
def test_settings_reject_bad_values_naming_the_field(values: dict[str, object], match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        SafetySettings(**values)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=match):  # the same, loading the settings
        load_settings(None, **{f"safety.{k}": v for k, v in values.items()})


# ---------------------------------------------------------------------- properties
action = st.one_of(
    st.tuples(st.just("manual"), st.floats(-1, 1), st.floats(-1, 1)),
    st.tuples(st.just("advance"), st.floats(0, 6)),
    st.tuples(
        st.sampled_from(
            ["heartbeat", "estop", "reset", "disarm", "arm", "open", "close", "take", "release"]
        )
    ),
)
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)
healths = st.builds(
    TrackingHealth,
    verdict=st.sampled_from(["none", "tracking", "doubtful", "lost"]),
    frame_age_s=st.none() | st.floats(0, 2) | anything,
    lost_for_s=st.floats(0, 5) | anything,
    confirmed_frames=st.integers(0, 6),
)


@settings(max_examples=150, deadline=None)
@given(
    steps=st.lists(st.tuples(action, healths), max_size=12),
    left=anything,
    right=anything,
    scale=st.floats(0.1, 50.0),
)
def test_step_never_nan_and_never_exceeds_limits(
    steps: list[tuple[tuple, TrackingHealth]], left: float, right: float, scale: float
) -> None:
    clock = FakeClock()
    sup = Supervisor(SafetySettings(manual_thrust_scale_n=scale), ThrustLimits(-25.0, 50.0), clock=clock)
    sup.acquire_lease("op1")
    sup.link_opened("op1")
    for act, health in steps:
        try:
            if act[0] == "manual":
                sup.manual("op1", act[1], act[2])
            elif act[0] == "advance":
                clock.advance(act[1])
            elif act[0] == "heartbeat":
                sup.heartbeat("op1")
            elif act[0] == "estop":
                sup.estop("op2")
            elif act[0] == "reset":
                sup.reset_estop(confirm=True)
            elif act[0] == "disarm":
                sup.disarm()
            elif act[0] == "arm":
                sup.arm("op1", target_selected=True, verdict=health.verdict)
            elif act[0] == "open":
                sup.link_opened("op1")
            elif act[0] == "close":
                sup.link_closed("op1")
            elif act[0] == "take":
                sup.acquire_lease("op1")
            elif act[0] == "release":
                sup.release_lease("op1")
        except SupervisorError:
            pass
        d = sup.step(Thrust(left, right), health, MIXER)
        out = d.thrust
        assert math.isfinite(out.left_n) and math.isfinite(out.right_n)
        assert -25.0 <= out.left_n <= 50.0 and -25.0 <= out.right_n <= 50.0
        if sup.estopped:
            assert out == ZERO and sup.mode == "estop"
        if not sup.armed and d.mode != "manual":
            assert out == ZERO
        if not sup.holder_link_open:
            assert out == ZERO
        if sup.holding:
            assert d.mode in ("hold", "manual", "stale", "idle", "estop")


def test_concurrent_callers_leave_a_consistent_latched_state(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The API threads and the control loop call at once; the lock keeps the rules intact.

    Bounded by iteration counts, not by time, so a busy machine changes nothing but speed.
    """
    sup = Supervisor()  # the real monotonic clock: heartbeats stay fresh within 0.5 s
    sup.acquire_lease("op1")
    sup.link_opened("op1")
    errors: list[BaseException | None] = []
    monkeypatch.setattr(threading, "excepthook", lambda args: errors.append(args.exc_value))
    before: list[Thrust] = []
    after: list[Thrust] = []
    estopped = threading.Event()
    driving = threading.Event()

    def operator() -> None:
        extra = 500  # keeps trying to drive and arm for this many rounds after the e-stop
        for _ in range(2_000_000):  # bounded
            if estopped.is_set():
                extra -= 1
                if extra < 0:
                    return
            sup.heartbeat("op1")
            with contextlib.suppress(SupervisorError):
                sup.manual("op1", 0.5, -0.2)
                sup.arm("op1", target_selected=True, verdict="tracking")

    def viewer() -> None:
        driving.wait(timeout=30)
        sup.estop("op2")
        estopped.set()
        for _ in range(500):
            sup.snapshot()
            _ = sup.events

    def loop() -> None:
        for _ in range(1_000_000):  # bounded; ends once it has seen 200 periods after the e-stop
            latched = estopped.is_set()
            out = sup.step(AUTO, OK, MIXER).thrust
            (after if latched else before).append(out)
            if out != ZERO:
                driving.set()
            if latched and len(after) >= 200:
                return

    threads = [threading.Thread(target=f) for f in (operator, viewer, loop)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads)
    assert not errors
    assert any(o != ZERO for o in before)  # it was driving before the e-stop
    assert after and all(o == ZERO for o in after)  # and never after it
    assert sup.estopped and not sup.armed


def test_events_are_stamped_on_the_loop_clock_while_timeouts_run_on_their_own() -> None:
    """``serve``: heartbeats on the wall clock, events on the loop's (here restarted near 0, as a
    simulator reset does), so a recording holds the events on the loop's timeline."""
    wall, loop_clock = FakeClock(), FakeClock()
    loop_clock.t_s = 3.0
    sup = Supervisor(SafetySettings(), ThrustLimits(-25.0, 50.0), clock=wall, event_clock=loop_clock)
    sup.acquire_lease("op1")
    sup.estop("op1")
    assert [t for t, _ in sup.events] == [3.0, 3.0]
    loop_clock.t_s = 0.5  # the world restarted; the heartbeat's age is still on the wall clock
    wall.advance(0.6)
    assert sup.step(AUTO, OK, MIXER).thrust == ZERO
    assert sup.events[-1] == (0.5, "no heartbeat for 0.5 s: thrust zeroed")
    assert sup.link_age_s == pytest.approx(0.6)


def test_a_heartbeat_or_manual_command_counts_as_of_when_it_was_sent(sup: Supervisor, clock: FakeClock) -> None:
    """Issue 27 item 6, the loop's side: what waited in a buffer arrives already old."""
    lease(sup)
    sup.manual("op1", 0.5, 0.0)
    assert step(sup) != ZERO and sup.mode == "manual"
    clock.advance(2.0)  # the server was frozen; these were queued meanwhile
    sup.heartbeat("op1", sent_s=clock.t_s - 1.9)
    sup.manual("op1", 0.5, 0.0, sent_s=clock.t_s - 1.0)  # older than manual_timeout_s: dropped
    assert step(sup) == ZERO
    assert str(sup.mode) == "idle"
    assert sup.link_age_s == pytest.approx(1.0)  # the dropped command was still a sign of life then
    sup.heartbeat("op1", sent_s=clock.t_s - 5.0)  # an older one never moves the age back
    assert sup.link_age_s == pytest.approx(1.0)
    sup.manual("op1", 0.5, 0.0, sent_s=clock.t_s - 0.01)  # fresh: drives again
    assert step(sup) != ZERO and sup.link_age_s == pytest.approx(0.01)
    sup.heartbeat("op1", sent_s=clock.t_s + 5.0)  # a send time in the future counts as now
    assert sup.link_age_s == 0.0
