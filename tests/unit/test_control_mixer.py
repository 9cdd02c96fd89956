"""Mixer: per-side limits, yaw authority first, never surge the other way than asked, never NaN."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvdash.config import ThrusterSettings
from usvdash.control import Mixer
from usvdash.errors import ConfigError
from usvdash.types import Wrench

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
FINITE = st.floats(min_value=-1e6, max_value=1e6)


def test_unclipped_allocation_is_exact() -> None:
    thrust = Mixer(-25.0, 50.0).mix(Wrench(40.0, 10.0))
    assert thrust.left_n == pytest.approx(15.0) and thrust.right_n == pytest.approx(25.0)


@given(ANY_FLOAT, ANY_FLOAT)
def test_output_always_finite_and_within_limits(t1: float, t2: float) -> None:
    thrust = Mixer(-25.0, 50.0).mix(Wrench(t1, t2))
    for side in (thrust.left_n, thrust.right_n):
        assert math.isfinite(side)
        assert -25.0 <= side <= 50.0


@given(FINITE, st.floats(min_value=-75.0, max_value=75.0))
def test_yaw_authority_kept_first(t1: float, t2: float) -> None:
    """Any T2 reachable without forward surge beyond the demand (``|T2| <= max(T1, 0) + 50``) is
    delivered exactly, whatever the surge demand."""
    got = Mixer(-25.0, 50.0).mix_info(Wrench(t1, t2)).achieved
    assert got.t2_n == pytest.approx(max(-(max(t1, 0.0) + 50.0), min(t2, max(t1, 0.0) + 50.0)), abs=1e-9)


@given(FINITE, FINITE)
def test_yaw_never_drives_the_boat_against_the_surge_demand(t1: float, t2: float) -> None:
    """Full yaw with -25..+50 N used to force T1 = +25 N: a boat asked to back off while turning
    hard gathered way forward. Surge never exceeds ``max(T1, 0)`` nor falls below ``min(T1, 0)``."""
    got = Mixer(-25.0, 50.0).mix_info(Wrench(t1, t2)).achieved
    assert got.t1_n <= max(t1, 0.0) + 1e-9
    assert got.t1_n >= min(t1, 0.0) - 1e-9


def test_backing_while_turning_hard_turns_on_the_spot() -> None:
    thrust = Mixer(-25.0, 50.0).mix(Wrench(-20.0, 200.0))
    assert thrust.left_n + thrust.right_n == pytest.approx(0.0)
    assert thrust.right_n - thrust.left_n == pytest.approx(50.0)
    gentle = Mixer(-25.0, 50.0).mix(Wrench(-20.0, 20.0))   # within reach: exactly as asked
    assert gentle.left_n == pytest.approx(-20.0) and gentle.right_n == pytest.approx(0.0)


def test_mixer_is_continuous_in_the_surge_demand() -> None:
    """No jump in thrust as T1 crosses zero under full yaw (a jump would chatter a sliding mode)."""
    m = Mixer(-25.0, 50.0)
    below, above = m.mix(Wrench(-1e-6, 500.0)), m.mix(Wrench(1e-6, 500.0))
    assert below.left_n == pytest.approx(above.left_n, abs=1e-5)
    assert below.right_n == pytest.approx(above.right_n, abs=1e-5)


@given(FINITE, FINITE)
def test_yaw_sign_never_flips_and_saturation_flag(t1: float, t2: float) -> None:
    res = Mixer(-25.0, 50.0).mix_info(Wrench(t1, t2))
    assert res.achieved.t2_n * t2 >= 0
    inside = abs(t2) <= 75.0 and -50.0 + abs(t2) <= t1 <= 100.0 - abs(t2)
    assert res.saturated == (not inside)


def test_full_speed_still_turns() -> None:
    thrust = Mixer(-25.0, 50.0).mix(Wrench(1000.0, 30.0))
    assert thrust.right_n - thrust.left_n == pytest.approx(30.0)
    assert thrust.right_n == pytest.approx(50.0)


def test_nan_wrench_gives_zero_thrust() -> None:
    res = Mixer().mix_info(Wrench(float("nan"), 3.0))
    assert (res.thrust.left_n, res.thrust.right_n) == (0.0, 0.0) and res.saturated


def test_from_settings_and_bad_limits() -> None:
    m = Mixer.from_settings(ThrusterSettings(min_n=-10.0, max_n=20.0))
    assert m.mix(Wrench(-100.0, 0.0)).left_n == pytest.approx(-10.0)
    with pytest.raises(ConfigError, match="max_n must be > 0, got -5"):
        Mixer(min_n=-1.0, max_n=-5.0)
    with pytest.raises(ConfigError, match="min_n must be <= 0"):
        Mixer(min_n=3.0, max_n=5.0)
