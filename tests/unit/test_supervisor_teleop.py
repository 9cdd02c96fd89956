"""Teleop: validation naming the field, the deadman expiry, and the wrench through the Mixer."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.control.mixer import Mixer
from usvdash.control.supervisor import manual_wrench
from usvdash.control.supervisor.teleop import Teleop, check_axis

MIXER = Mixer(-25.0, 50.0)


def test_command_lives_manual_timeout_then_expires() -> None:
    teleop = Teleop(manual_timeout_s=0.5, scale_n=None, max_n=50.0)
    assert teleop.set(0.5, 0.0, now_s=10.0) is True  # starts manual driving
    assert teleop.set(0.6, 0.0, now_s=10.1) is False  # a refresh
    assert teleop.live(10.6) is not None
    assert teleop.expire(10.6) is False
    assert teleop.live(10.61) is None and teleop.wrench(10.61) is None
    assert teleop.expire(10.61) is True
    assert teleop.expire(10.7) is False
    assert teleop.clear() is False


def test_full_surge_is_scale_per_side_through_the_mixer() -> None:
    teleop = Teleop(0.5, scale_n=None, max_n=50.0)
    assert teleop.scale_n == 25.0  # default: min(25, max_n)
    teleop.set(1.0, 0.0, 0.0)
    wrench = teleop.wrench(0.0)
    assert wrench is not None
    assert (wrench.t1_n, wrench.t2_n) == (50.0, 0.0)
    out = MIXER.mix(wrench)
    assert out.left_n == out.right_n == pytest.approx(25.0)


def test_positive_yaw_turns_left_and_full_yaw_keeps_turning_at_full_surge() -> None:
    out = MIXER.mix(manual_wrench(0.0, 0.5, 25.0))
    assert out.right_n > 0 > out.left_n and out.right_n == pytest.approx(-out.left_n)
    out = MIXER.mix(manual_wrench(1.0, 1.0, 25.0))
    assert out.left_n == pytest.approx(0.0) and out.right_n == pytest.approx(25.0)


def test_scale_is_settable_and_validated() -> None:
    teleop = Teleop(0.5, scale_n=10.0, max_n=50.0)
    teleop.set(-0.5, 0.0, 0.0)
    wrench = teleop.wrench(0.0)
    assert wrench is not None and MIXER.mix(wrench) == MIXER.mix(manual_wrench(-0.5, 0.0, 10.0))
    assert MIXER.mix(wrench).left_n == pytest.approx(-5.0)
    with pytest.raises(ValueError, match=r"manual_thrust_scale_n must be in \(0, 50.0\] N, got 500.0"):
        teleop.scale_n = 500.0
    with pytest.raises(ValueError, match="manual_thrust_scale_n must be in"):
        Teleop(0.5, scale_n=math.nan, max_n=50.0)
    assert Teleop(0.5, scale_n=None, max_n=10.0).scale_n == 10.0  # the default fits the limits
    with pytest.raises(ValueError, match="manual_timeout_s must be a finite number > 0"):
        Teleop(0.0, scale_n=None, max_n=50.0)


@pytest.mark.parametrize(
    ("surge", "yaw", "field"),
    [
        (1.5, 0.0, "surge"),
        (0.0, -1.01, "yaw"),
        (math.nan, 0.0, "surge"),
        (0.0, math.inf, "yaw"),
        (True, 0.0, "surge"),
        ("0.5", 0.0, "surge"),
    ],
)
def test_command_fields_are_validated_by_name(surge: object, yaw: object, field: str) -> None:
    teleop = Teleop(0.5, scale_n=None, max_n=50.0)
    with pytest.raises(ValueError, match=f"manual.{field} must be a number in -1..1"):
        teleop.set(surge, yaw, 0.0)  # type: ignore[arg-type]
    assert teleop.live(0.0) is None


def test_check_axis_accepts_ints_as_floats() -> None:
    assert check_axis("surge", 1) == 1.0 and isinstance(check_axis("surge", -1), float)


@settings(max_examples=200, deadline=None)
@given(surge=st.floats(-1, 1), yaw=st.floats(-1, 1), scale=st.floats(0.1, 50.0))
def test_manual_sides_never_exceed_scale_and_keep_the_ratio(
    surge: float, yaw: float, scale: float
) -> None:
    out = Mixer(-50.0, 50.0).mix(manual_wrench(surge, yaw, scale))
    assert abs(out.left_n) <= scale + 1e-9 and abs(out.right_n) <= scale + 1e-9
    norm = max(1.0, abs(surge - yaw), abs(surge + yaw))
    assert out.left_n == pytest.approx(scale * (surge - yaw) / norm, abs=1e-9)
    assert out.right_n == pytest.approx(scale * (surge + yaw) / norm, abs=1e-9)
