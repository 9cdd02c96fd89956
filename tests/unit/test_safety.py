"""Safety supervisor: deadman, lease, arming refusals, latched e-stop, and the gate's limits.

A fake clock drives time, so the 0.5 s / 5 s rules are tested exactly and without sleeps.
"""

from __future__ import annotations

import math
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.config import Settings
from usvdash.control.safety import Safety, SafetyError
from usvdash.types import Thrust

AUTO = Thrust(30.0, 20.0)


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
def safety(clock: FakeClock) -> Safety:
    return Safety(heartbeat_timeout_s=0.5, disarm_timeout_s=5.0, manual_timeout_s=0.5, clock=clock)


def armed(safety: Safety, client: str = "op1") -> Safety:
    safety.acquire_lease(client)
    safety.heartbeat(client)
    safety.arm(client, target_selected=True, tracker_healthy=True)
    return safety


def test_zero_thrust_unless_armed_or_manual(safety: Safety) -> None:
    assert safety.mode == "idle"
    assert safety.gate(AUTO) == Thrust.zero()
    safety.acquire_lease("op1")
    safety.heartbeat("op1")
    assert safety.gate(AUTO) == Thrust.zero()  # lease and heartbeat alone do not enable thrust
    safety.arm("op1", target_selected=True, tracker_healthy=True)
    assert safety.mode == "auto"  # type: ignore[comparison-overlap]  # mypy keeps the earlier narrowing across arm()
    assert safety.gate(AUTO) == AUTO
    safety.disarm()
    assert safety.gate(AUTO) == Thrust.zero()
    assert safety.mode == "idle"


def test_heartbeat_timeouts_zero_then_disarm_and_release(safety: Safety, clock: FakeClock) -> None:
    armed(safety)
    clock.advance(0.49)
    assert safety.gate(AUTO) == AUTO
    clock.advance(0.02)  # 0.51 s without a heartbeat
    safety.tick()
    assert safety.gate(AUTO) == Thrust.zero()
    assert safety.armed and safety.lease_holder == "op1"
    safety.heartbeat("op1")  # link back before 5 s: thrust resumes, still armed
    assert safety.gate(AUTO) == AUTO
    clock.advance(4.9)
    safety.tick()
    assert safety.armed and safety.gate(AUTO) == Thrust.zero()
    clock.advance(0.2)  # 5.1 s
    safety.tick()
    assert not safety.armed
    assert safety.lease_holder is None
    assert safety.link_age_s is None
    assert safety.gate(AUTO) == Thrust.zero()
    texts = [text for _, text in safety.events]
    assert any("thrust zeroed" in t for t in texts)
    assert any("lease released" in t for t in texts)


def test_gate_enforces_heartbeat_even_without_tick(safety: Safety, clock: FakeClock) -> None:
    armed(safety)
    clock.advance(0.6)
    assert safety.gate(AUTO) == Thrust.zero()


def test_only_lease_holder_heartbeats_count(safety: Safety, clock: FakeClock) -> None:
    armed(safety, "op1")
    clock.advance(0.4)
    assert safety.heartbeat("op2") is False
    clock.advance(0.2)
    assert safety.gate(AUTO) == Thrust.zero()
    assert safety.link_age_s == pytest.approx(0.6)


def test_manual_drives_without_arming_and_expires(safety: Safety, clock: FakeClock) -> None:
    safety.acquire_lease("op1")
    safety.manual("op1", surge=1.0, yaw=0.0)
    assert safety.mode == "manual"
    out = safety.gate(None)
    assert out.left_n == out.right_n == pytest.approx(safety.manual_thrust_scale_n)
    safety.manual("op1", surge=0.0, yaw=0.5)  # positive yaw turns left: T_R > T_L
    out = safety.gate(None)
    assert out.right_n > 0 > out.left_n
    assert out.right_n == pytest.approx(-out.left_n)
    clock.advance(0.51)
    assert safety.gate(None) == Thrust.zero()
    safety.tick()
    assert safety.mode == "idle"  # type: ignore[comparison-overlap]  # mypy keeps the earlier narrowing across tick()


def test_manual_overrides_auto_and_keeps_yaw_at_full_surge(safety: Safety) -> None:
    armed(safety)
    safety.manual("op1", surge=1.0, yaw=1.0)
    out = safety.gate(AUTO)
    assert out != AUTO
    assert out.right_n == pytest.approx(safety.manual_thrust_scale_n)
    assert out.left_n == pytest.approx(0.0)


def test_manual_scale_is_settable_and_validated(safety: Safety) -> None:
    safety.manual_thrust_scale_n = 10.0
    safety.acquire_lease("op1")
    safety.manual("op1", surge=-0.5, yaw=0.0)
    assert safety.gate(None) == Thrust(-5.0, -5.0)
    with pytest.raises(ValueError, match="manual_thrust_scale_n must be in"):
        safety.manual_thrust_scale_n = 500.0
    assert Safety(max_thrust_n=10.0).manual_thrust_scale_n == 10.0  # default fits the limits


@pytest.mark.parametrize(
    ("surge", "yaw", "field"),
    [(1.5, 0.0, "surge"), (0.0, -1.01, "yaw"), (math.nan, 0.0, "surge"), (0.0, math.inf, "yaw")],
)
def test_manual_validates_fields(safety: Safety, surge: float, yaw: float, field: str) -> None:
    safety.acquire_lease("op1")
    with pytest.raises(ValueError, match=f"manual.{field} must be"):
        safety.manual("op1", surge=surge, yaw=yaw)
    assert safety.gate(None) == Thrust.zero()


def test_only_lease_holder_can_drive_or_arm(safety: Safety) -> None:
    safety.acquire_lease("op1")
    with pytest.raises(SafetyError, match="no control lease") as exc:
        safety.manual("op2", surge=0.5, yaw=0.0)
    assert exc.value.reason == "no_lease"
    with pytest.raises(SafetyError, match="does not hold the control lease"):
        safety.arm("op2", target_selected=True, tracker_healthy=True)
    assert safety.gate(AUTO) == Thrust.zero()


def test_lease_conflict_and_explicit_take_over(safety: Safety) -> None:
    armed(safety, "op1")
    with pytest.raises(SafetyError, match="held by 'op1'"):
        safety.acquire_lease("op2")
    assert safety.lease_holder == "op1" and safety.armed
    safety.acquire_lease("op2", take_over=True)
    assert safety.lease_holder == "op2"
    assert not safety.armed  # the new operator arms on purpose
    assert safety.release_lease("op1") is False  # not the holder: changes nothing
    assert safety.lease_holder == "op2"
    assert safety.release_lease("op2") is True
    assert safety.lease_holder is None


def test_release_lease_disarms(safety: Safety) -> None:
    armed(safety)
    safety.release_lease("op1")
    assert not safety.armed and safety.gate(AUTO) == Thrust.zero()


@pytest.mark.parametrize(
    ("setup", "kwargs", "reason", "match"),
    [
        ("estop", {}, "estop", "e-stop is latched"),
        ("no_lease", {}, "no_lease", "does not hold the control lease"),
        ("stale", {}, "no_heartbeat", "no heartbeat"),
        ("ok", {"target_selected": False}, "no_target", "no target selected"),
        ("ok", {"tracker_healthy": False}, "tracker_unhealthy", "tracker is not healthy"),
    ],
)
def test_arming_refused_with_each_reason(
    safety: Safety, clock: FakeClock, setup: str, kwargs: dict[str, bool], reason: str, match: str
) -> None:
    if setup != "no_lease":
        safety.acquire_lease("op1")
    if setup == "estop":
        safety.estop("op2")
    if setup == "stale":
        clock.advance(0.6)
    args = {"target_selected": True, "tracker_healthy": True} | kwargs
    with pytest.raises(SafetyError, match=match) as exc:
        safety.arm("op1", **args)
    assert exc.value.reason == reason
    assert not safety.armed
    assert safety.gate(AUTO) == Thrust.zero()


def test_estop_latched_wins_and_reset_needs_confirm(safety: Safety, clock: FakeClock) -> None:
    armed(safety)
    safety.manual("op1", surge=1.0, yaw=0.0)
    safety.estop("op2")  # any operator, lease or not
    assert safety.mode == "estop" and safety.estopped and not safety.armed
    assert safety.gate(AUTO) == Thrust.zero()
    with pytest.raises(SafetyError, match="e-stop is latched"):
        safety.manual("op1", surge=1.0, yaw=0.0)
    safety.heartbeat("op1")
    assert safety.gate(AUTO) == Thrust.zero()
    with pytest.raises(SafetyError, match="e-stop is latched"):
        safety.arm("op1", target_selected=True, tracker_healthy=True)
    clock.advance(60.0)  # latched: time does not clear it
    safety.tick()
    assert safety.estopped
    with pytest.raises(SafetyError, match="confirm"):
        safety.reset_estop(confirm=False)
    assert safety.estopped
    safety.reset_estop(confirm=True)
    assert not safety.estopped and not safety.armed and safety.mode == "idle"
    assert safety.gate(AUTO) == Thrust.zero()


def test_target_lost_mode_still_passes_guidance_thrust(safety: Safety) -> None:
    armed(safety)
    safety.set_target_lost(True)
    assert safety.mode == "lost"
    hold = Thrust(3.0, 3.0)
    assert safety.gate(hold) == hold
    safety.set_target_lost(False)
    assert safety.mode == "auto"  # type: ignore[comparison-overlap]  # mypy keeps the narrowing across set_target_lost()


def test_bad_auto_thrust_gives_zero_and_limits_clip(safety: Safety) -> None:
    armed(safety)
    assert safety.gate(Thrust(math.nan, 10.0)) == Thrust.zero()
    assert safety.gate(Thrust(10.0, -math.inf)) == Thrust.zero()
    assert safety.gate(None) == Thrust.zero()
    assert safety.gate(Thrust(1e6, -1e6)) == Thrust(50.0, -25.0)


def test_constructor_rejects_bad_timeouts(clock: FakeClock) -> None:
    with pytest.raises(ValueError, match="heartbeat_timeout_s must be"):
        Safety(heartbeat_timeout_s=-1.0, clock=clock)
    with pytest.raises(ValueError, match="disarm_timeout_s must be >="):
        Safety(heartbeat_timeout_s=1.0, disarm_timeout_s=0.5, clock=clock)


def test_from_settings_uses_api_timeouts_and_thruster_limits() -> None:
    cfg = Settings()
    cfg.api.heartbeat_timeout_s = 0.3
    safety = Safety.from_settings(cfg)
    assert safety.heartbeat_timeout_s == 0.3
    assert safety.max_thrust_n == cfg.sim.thrusters.max_n
    assert safety.min_thrust_n == cfg.sim.thrusters.min_n


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)
action = st.one_of(
    st.tuples(st.just("manual"), st.floats(-1, 1), st.floats(-1, 1)),
    st.tuples(st.just("advance"), st.floats(0, 6)),
    st.tuples(st.sampled_from(["heartbeat", "tick", "estop", "reset", "disarm", "arm", "lost"])),
)


@settings(max_examples=150, deadline=None)
@given(
    actions=st.lists(action, max_size=12),
    left=finite_or_not,
    right=finite_or_not,
    scale=st.floats(0.1, 50.0),
)
def test_gate_never_nan_and_never_exceeds_limits(
    actions: list[tuple], left: float, right: float, scale: float
) -> None:
    clock = FakeClock()
    safety = Safety(clock=clock, manual_thrust_scale_n=scale, min_thrust_n=-25.0, max_thrust_n=50.0)
    safety.acquire_lease("op1")
    for act in actions:
        try:
            if act[0] == "manual":
                safety.manual("op1", act[1], act[2])
            elif act[0] == "advance":
                clock.advance(act[1])
            elif act[0] == "heartbeat":
                safety.heartbeat("op1")
            elif act[0] == "tick":
                safety.tick()
            elif act[0] == "estop":
                safety.estop("op1")
            elif act[0] == "reset":
                safety.reset_estop(confirm=True)
            elif act[0] == "disarm":
                safety.disarm()
            elif act[0] == "arm":
                safety.arm("op1", target_selected=True, tracker_healthy=True)
            elif act[0] == "lost":
                safety.set_target_lost(safety.mode != "lost")
        except SafetyError:
            pass
        out = safety.gate(Thrust(left, right))
        assert math.isfinite(out.left_n) and math.isfinite(out.right_n)
        assert -25.0 <= out.left_n <= 50.0 and -25.0 <= out.right_n <= 50.0
        if safety.estopped:
            assert out == Thrust.zero()
        if not safety.armed and safety.mode != "manual":
            assert out == Thrust.zero()


def test_concurrent_callers_leave_a_consistent_latched_state() -> None:
    """The API thread and the control loop call at once; the lock keeps the rules intact."""
    safety = Safety()
    safety.acquire_lease("op1")
    errors: list[BaseException] = []
    outputs: list[Thrust] = []
    stop = threading.Event()

    def operator() -> None:
        try:
            while not stop.is_set():
                safety.heartbeat("op1")
                try:
                    safety.manual("op1", 0.5, -0.2)
                    safety.arm("op1", target_selected=True, tracker_healthy=True)
                except SafetyError:
                    pass
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    def loop() -> None:
        try:
            while not stop.is_set():
                safety.tick()
                outputs.append(safety.gate(AUTO))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=operator), threading.Thread(target=loop)]
    for t in threads:
        t.start()
    time.sleep(0.1)
    safety.estop("op2")
    after = len(outputs)
    time.sleep(0.1)
    stop.set()
    for t in threads:
        t.join()
    assert not errors
    assert any(o != Thrust.zero() for o in outputs[:after])  # it was driving before
    assert all(o == Thrust.zero() for o in outputs[after + 1 :])  # and never after the e-stop
    assert safety.estopped and not safety.armed
