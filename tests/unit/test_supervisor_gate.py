"""The gate, rule by rule: a pure function, so each test builds one ``GateInputs``."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.control.supervisor import (
    GateInputs,
    ThrustLimits,
    TrackingHealth,
    frame_is_fresh,
    gate,
)
from usvdash.types import Thrust

LIMITS = ThrustLimits(min_n=-25.0, max_n=50.0)
AUTO = Thrust(30.0, 20.0)
MANUAL = Thrust(10.0, -10.0)
ZERO = Thrust.zero()
TRACKING = TrackingHealth(verdict="tracking", frame_age_s=0.05, confirmed_frames=10, camera_hz=30.0)


def driving(**changes: object) -> GateInputs:
    """Armed, holder present with a fresh heartbeat and open link, tracking: auto passes."""
    base = GateInputs(
        estopped=False,
        armed=True,
        holder_present=True,
        holder_link_open=True,
        heartbeat_age_s=0.1,
        manual_thrust=None,
        auto_thrust=AUTO,
        health=TRACKING,
    )
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def health(**changes: object) -> TrackingHealth:
    return dataclasses.replace(TRACKING, **changes)  # type: ignore[arg-type]


def test_driving_normally_passes_auto_with_no_reason() -> None:
    d = gate(driving(), LIMITS)
    assert (d.thrust, d.mode, d.reason, d.hold, d.stale) == (AUTO, "auto", "", False, False)


def test_rule1_estop_wins_over_manual_and_auto() -> None:
    d = gate(driving(estopped=True, manual_thrust=MANUAL), LIMITS)
    assert d.thrust == ZERO and d.mode == "estop" and "e-stop" in d.reason


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"holder_present": False}, "nobody holds the control lease"),
        ({"holder_link_open": False}, "control link is closed"),
        ({"heartbeat_age_s": 0.51}, "no heartbeat"),
        ({"heartbeat_age_s": None}, "no heartbeat"),
        ({"heartbeat_age_s": math.nan}, "no heartbeat"),
    ],
)
@pytest.mark.parametrize("manual", [None, MANUAL])
def test_rule2_no_holder_closed_link_or_old_heartbeat_zero_manual_or_auto(
    changes: dict[str, object], match: str, manual: Thrust | None
) -> None:
    d = gate(driving(manual_thrust=manual, **changes), LIMITS)
    assert d.thrust == ZERO and d.mode == "idle"
    assert match in d.reason


def test_rule2_heartbeat_at_the_limit_still_drives() -> None:
    assert gate(driving(heartbeat_age_s=0.5), LIMITS).thrust == AUTO


def test_rule3_live_manual_drives_even_disarmed_and_overrides_auto() -> None:
    assert gate(driving(manual_thrust=MANUAL), LIMITS).thrust == MANUAL
    d = gate(driving(manual_thrust=MANUAL, armed=False, health=TrackingHealth()), LIMITS)
    assert (d.thrust, d.mode, d.reason) == (MANUAL, "manual", "")


def test_rule3_manual_ignores_stale_frames_and_holds() -> None:
    stale = health(frame_age_s=5.0, verdict="lost", lost_for_s=9.0)
    d = gate(driving(manual_thrust=MANUAL, health=stale, holding=True), LIMITS)
    assert d.thrust == MANUAL and not d.stale and not d.hold


def test_rule4_not_armed_is_idle() -> None:
    d = gate(driving(armed=False), LIMITS)
    assert d.thrust == ZERO and d.mode == "idle" and d.reason == "disarmed"


def test_rule5_no_target_is_idle() -> None:
    d = gate(driving(health=TrackingHealth()), LIMITS)
    assert d.thrust == ZERO and d.mode == "idle" and "no target" in d.reason


@pytest.mark.parametrize("age", [None, 0.51, 3.0, math.nan, math.inf, -0.1])
def test_rule6_stale_or_missing_frame_gives_zero_and_stale(age: float | None) -> None:
    d = gate(driving(health=health(frame_age_s=age)), LIMITS)
    assert d.thrust == ZERO and d.mode == "stale" and d.stale and not d.hold
    assert "limit 0.5 s" in d.reason


def test_rule6_frame_at_the_limit_is_fresh() -> None:
    assert gate(driving(health=health(frame_age_s=0.5)), LIMITS).thrust == AUTO
    assert frame_is_fresh(0.0, 0.5) and not frame_is_fresh(None, 0.5)


def test_rule6_stale_comes_before_coast_and_hold() -> None:
    lost = health(frame_age_s=1.0, verdict="lost", lost_for_s=5.0)
    d = gate(driving(health=lost, holding=True), LIMITS)
    assert d.mode == "stale" and d.stale and not d.hold


@pytest.mark.parametrize("lost_for_s", [2.01, 10.0, math.nan])
def test_rule7_lost_longer_than_coast_holds(lost_for_s: float) -> None:
    d = gate(driving(health=health(verdict="lost", lost_for_s=lost_for_s, confirmed_frames=0)), LIMITS)
    assert d.thrust == ZERO and d.mode == "hold" and d.hold
    assert "coast limit 2.0 s" in d.reason


@pytest.mark.parametrize(
    ("verdict", "confirmed"), [("tracking", 2), ("doubtful", 10), ("lost", 0), ("tracking", 0)]
)
def test_rule8_latched_hold_until_confirmed(verdict: str, confirmed: int) -> None:
    h = health(verdict=verdict, confirmed_frames=confirmed, lost_for_s=0.1 if verdict == "lost" else 0.0)
    d = gate(driving(health=h, holding=True), LIMITS)
    assert d.thrust == ZERO and d.mode == "hold" and d.hold
    assert "waiting for 3 confirmed frames" in d.reason


def test_rule8_hold_released_after_resume_frames() -> None:
    d = gate(driving(health=health(confirmed_frames=3), holding=True), LIMITS)
    assert d.thrust == AUTO and d.mode == "auto" and not d.hold
    d = gate(driving(health=health(confirmed_frames=4), holding=True, resume_frames=5), LIMITS)
    assert d.mode == "hold"


def test_rule9_lost_within_coast_coasts_on_the_filter() -> None:
    h = health(verdict="lost", lost_for_s=1.5, confirmed_frames=0)
    d = gate(driving(health=h), LIMITS)
    assert d.thrust == AUTO and d.mode == "coast" and not d.hold
    assert "coasting on the target filter" in d.reason
    d = gate(driving(health=h, auto_thrust=None), LIMITS)
    assert d.thrust == ZERO and d.mode == "coast"
    assert gate(driving(health=health(verdict="lost", lost_for_s=2.0)), LIMITS).mode == "coast"
    assert gate(driving(health=h, coast_s=1.0), LIMITS).mode == "hold"


def test_rule10_range_sensor_track_drives_within_range_follow_s() -> None:
    h = health(verdict="lost", lost_for_s=9.0, confirmed_frames=0, range_tracked=True)
    d = gate(driving(health=h, range_follow_s=15.0), LIMITS)
    assert d.thrust == AUTO and d.mode == "range" and not d.hold
    assert "following its range-sensor track (at most 15.0 s)" in d.reason
    d = gate(driving(health=h, range_follow_s=15.0, auto_thrust=None), LIMITS)
    assert d.thrust == ZERO and d.mode == "range"
    # within the coast it is a coast, whatever the range sensor says
    assert gate(driving(health=dataclasses.replace(h, lost_for_s=1.0), range_follow_s=15.0), LIMITS).mode == "coast"


@pytest.mark.parametrize(
    ("lost_for_s", "flag", "limit_s", "why"),
    [(15.01, "range_tracked", 15.0, "range-sensor limit"), (math.nan, "range_tracked", 15.0, "range-sensor limit"),
     (9.0, None, 15.0, "coast limit"), (9.0, "range_tracked", 0.0, "range-sensor limit"),
     (2.5, "range_tracked", 2.0, "range-sensor limit"),
     (10.01, "detouring", 10.0, "detour limit"), (math.nan, "detouring", 10.0, "detour limit"),
     (7.0, "detouring", 0.0, "detour limit")],
)
def test_rule7_the_range_sensor_and_a_blind_detour_are_bounded(
    lost_for_s: float, flag: str | None, limit_s: float, why: str
) -> None:
    """Past its own limit (0: never) neither the LiDAR's track nor a blind detour keeps the boat going."""
    h = health(verdict="lost", lost_for_s=lost_for_s, confirmed_frames=0, **({flag: True} if flag else {}))
    d = gate(driving(health=h, range_follow_s=limit_s, detour_coast_s=limit_s), LIMITS)
    assert d.thrust == ZERO and d.mode == "hold" and d.hold
    assert why in d.reason


@pytest.mark.parametrize("flag", ["range_tracked", "detouring"])
def test_rule8_a_latched_hold_is_not_left_on_the_range_sensor_or_a_detour(flag: str) -> None:
    h = health(verdict="lost", lost_for_s=3.0, confirmed_frames=0, **{flag: True})
    d = gate(driving(health=h, holding=True, range_follow_s=15.0, detour_coast_s=10.0), LIMITS)
    assert d.thrust == ZERO and d.mode == "hold"


def test_rule9_a_blind_detour_coasts_within_detour_coast_s() -> None:
    """The avoidance layer's way round a pier turned the camera off the target: coast, bounded."""
    h = health(verdict="lost", lost_for_s=7.0, confirmed_frames=0, detouring=True)
    d = gate(driving(health=h, detour_coast_s=10.0), LIMITS)
    assert d.thrust == AUTO and d.mode == "coast" and not d.hold
    assert "going round an obstacle" in d.reason and "(at most 10.0 s)" in d.reason
    # the range sensor on the target too: its rule, the longer one, is the one shown
    ranged = dataclasses.replace(h, range_tracked=True)
    assert gate(driving(health=ranged, detour_coast_s=10.0, range_follow_s=15.0), LIMITS).mode == "range"


def test_rule11_no_auto_thrust_gives_zero() -> None:
    d = gate(driving(auto_thrust=None), LIMITS)
    assert d.thrust == ZERO and d.mode == "auto" and "no fresh setpoint" in d.reason


def test_rule12_doubtful_still_drives() -> None:
    assert gate(driving(health=health(verdict="doubtful")), LIMITS).thrust == AUTO


@pytest.mark.parametrize(
    "bad", [Thrust(math.nan, 10.0), Thrust(10.0, -math.inf), Thrust(math.inf, math.inf)]
)
@pytest.mark.parametrize("source", ["auto", "manual"])
def test_non_finite_thrust_gives_zero_on_both_sides(bad: Thrust, source: str) -> None:
    inputs = driving(auto_thrust=bad) if source == "auto" else driving(manual_thrust=bad)
    d = gate(inputs, LIMITS)
    assert d.thrust == ZERO
    assert "not finite: zero on both sides" in d.reason


def test_thrust_is_clipped_per_side() -> None:
    assert gate(driving(auto_thrust=Thrust(1e6, -1e6)), LIMITS).thrust == Thrust(50.0, -25.0)
    assert gate(driving(manual_thrust=Thrust(-99.0, 51.0)), LIMITS).thrust == Thrust(-25.0, 50.0)


def test_thrust_limits_are_validated() -> None:
    with pytest.raises(ValueError, match="min_n must be a finite number <= 0, got 1.0"):
        ThrustLimits(min_n=1.0)
    with pytest.raises(ValueError, match="max_n must be a finite number > 0"):
        ThrustLimits(max_n=math.nan)


def test_tracking_health_is_validated() -> None:
    with pytest.raises(ValueError, match="verdict must be one of: none, tracking, doubtful, lost"):
        TrackingHealth(verdict="gone")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="confirmed_frames must be an int >= 0"):
        TrackingHealth(confirmed_frames=-1)


# ---------------------------------------------------------------------- properties
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)
maybe_thrust = st.none() | st.builds(Thrust, anything, anything)
healths = st.builds(
    TrackingHealth,
    verdict=st.sampled_from(["none", "tracking", "doubtful", "lost"]),
    frame_age_s=st.none() | anything,
    lost_for_s=anything,
    confirmed_frames=st.integers(0, 20),
    camera_hz=anything,
)
inputs_strategy = st.builds(
    GateInputs,
    estopped=st.booleans(),
    armed=st.booleans(),
    holder_present=st.booleans(),
    holder_link_open=st.booleans(),
    heartbeat_age_s=st.none() | anything,
    manual_thrust=maybe_thrust,
    auto_thrust=maybe_thrust,
    health=healths,
    holding=st.booleans(),
    heartbeat_timeout_s=st.floats(0.01, 10.0),
    coast_s=st.floats(0.0, 10.0),
    max_frame_age_s=st.floats(0.01, 10.0),
    resume_frames=st.integers(1, 10),
)
limits_strategy = st.builds(ThrustLimits, st.floats(-100.0, 0.0), st.floats(0.1, 100.0))


@settings(max_examples=400, deadline=None)
@given(inputs=inputs_strategy, limits=limits_strategy)
def test_thrust_always_finite_within_limits_and_estop_wins(
    inputs: GateInputs, limits: ThrustLimits
) -> None:
    d = gate(inputs, limits)
    for side in (d.thrust.left_n, d.thrust.right_n):
        assert math.isfinite(side)
        assert limits.min_n <= side <= limits.max_n
    if inputs.estopped:
        assert d.thrust == ZERO and d.mode == "estop"
    if not (inputs.holder_present and inputs.holder_link_open):
        assert d.thrust == ZERO
    if d.mode not in ("manual", "auto", "coast"):
        assert d.thrust == ZERO
    if d.mode == "manual":
        assert inputs.manual_thrust is not None
    if d.mode in ("auto", "coast") and d.thrust != ZERO:
        assert inputs.armed and inputs.auto_thrust is not None
    if d.hold or d.stale:
        assert d.thrust == ZERO
