"""Mixer: per-side limits, yaw authority first, never NaN."""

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
    """Any reachable T2 is delivered exactly, whatever the surge demand."""
    got = Mixer(-25.0, 50.0).mix_info(Wrench(t1, t2)).achieved
    assert got.t2_n == pytest.approx(t2, abs=1e-9)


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
