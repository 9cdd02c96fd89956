"""The heading filter (compass + gyro): follows turns without lag, averages the compass noise,
removes the gyro's bias, restarts on a jump; and the controllers run on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvdash.control import make_controller
from usvdash.control.heading_filter import HeadingFilter, heading_filter_rad_s
from usvdash.types import Setpoint, VehicleState, wrap_angle

DT = 0.02


def _run(f: HeadingFilter, *, bias: float = 0.0, seconds: float = 60.0, seed: int = 0
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A boat weaving (r = 0.3 sin(0.5 t), psi = 0.6 (1 - cos(0.5 t))) read with the simulated
    IMU's noise (0.005 rad, 0.002 rad/s)."""
    rng = np.random.default_rng(seed)
    n = int(seconds / DT)
    truth, est, raw = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        r = 0.3 * math.sin(0.5 * k * DT)
        psi = wrap_angle(0.6 * (1.0 - math.cos(0.5 * k * DT)))
        meas = wrap_angle(psi + 0.005 * rng.standard_normal())
        got, _ = f.update(meas, r + bias + 0.002 * rng.standard_normal(), DT)
        truth[k], est[k], raw[k] = psi, got, meas
    return truth, est, raw


def test_bandwidth_from_the_imu_noise() -> None:
    assert heading_filter_rad_s(0.005, 0.002) == pytest.approx(0.2)
    assert heading_filter_rad_s(0.0, 0.002) == 5.0


def test_follows_a_turn_and_averages_the_compass_noise() -> None:
    truth, est, raw = _run(HeadingFilter(0.2))
    tail = slice(len(truth) // 4, None)
    err = np.array([wrap_angle(e - t) for e, t in zip(est[tail], truth[tail], strict=True)])
    raw_err = np.array([wrap_angle(e - t) for e, t in zip(raw[tail], truth[tail], strict=True)])
    assert abs(err.mean()) < 0.001  # no lag in the turn: the gyro carries it
    assert err.std() < 0.25 * raw_err.std()


def test_gyro_bias_is_estimated_and_leaves_no_offset() -> None:
    f = HeadingFilter(0.2)
    truth, est, _ = _run(f, bias=0.01, seconds=120.0)
    tail = slice(len(truth) // 2, None)
    err = np.array([wrap_angle(e - t) for e, t in zip(est[tail], truth[tail], strict=True)])
    assert abs(err.mean()) < 0.001
    assert f.bias_rad_s == pytest.approx(0.01, abs=0.002)


def test_a_jump_restarts_from_the_reading_and_zero_passes_through() -> None:
    f = HeadingFilter(0.2)
    for _ in range(100):
        f.update(0.0, 0.0, DT)
    assert f.update(1.0, 0.0, DT)[0] == 1.0
    assert HeadingFilter(0.0).update(0.3, 0.1, DT) == (0.3, 0.1)


@pytest.mark.parametrize("name", ["pid", "smc", "lqr"])
def test_controllers_act_on_the_filtered_heading(name: str) -> None:
    """The same noisy readings: the filtered law's yaw command varies far less than the raw one."""
    rng = np.random.default_rng(3)
    readings = 0.005 * rng.standard_normal(500)
    spread = {}
    for w in (0.0, 0.2):
        ctrl = make_controller(name, psi_filter_rad_s=w)
        t2 = [ctrl.step(VehicleState(psi_rad=float(p), u_m_s=1.0), Setpoint(0.0, 1.0), DT).t2_n
              for p in readings]
        spread[w] = float(np.std(np.diff(t2[100:])))
    assert spread[0.2] < 0.3 * spread[0.0]
