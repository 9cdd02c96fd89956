"""Target filter: constant-velocity Kalman on world bearing and range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvdash.pipeline.target_filter import CvKalman, TargetFilter


def test_range_ramp_velocity_is_estimated() -> None:
    rng = np.random.default_rng(0)
    f = TargetFilter(range_sigma_m=0.05)
    for k in range(150):  # 5 s at 30 Hz, target opening at 0.6 m/s
        t = k / 30
        f.update(t, 0.2, 10.0 + 0.6 * t + rng.normal(0, 0.05))
    est = f.estimate(5.0)
    assert est is not None and est.range_rate_m_s == pytest.approx(0.6, abs=0.05)
    assert est.range_m == pytest.approx(13.0, abs=0.1)


def test_prediction_coasts_through_missing_measurements() -> None:
    f = TargetFilter()
    for k in range(90):
        t = k / 30
        f.update(t, 0.1 * t, 10.0 - 0.5 * t)
    for k in range(90, 150):  # 2 s with nothing
        f.update(k / 30, None, None)
    est = f.estimate(5.0)
    assert est is not None
    assert est.bearing_world_rad == pytest.approx(0.5, abs=0.02)
    assert est.range_m == pytest.approx(7.5, abs=0.1)


def test_bearing_wraps_across_pi() -> None:
    kf = CvKalman(0.2, 0.01, angular=True)
    for k in range(60):
        t = k / 30
        kf.update(math.remainder(math.pi - 0.3 + 0.3 * t, 2 * math.pi), t)  # crosses +pi at t=1
    assert kf.v == pytest.approx(0.3, abs=0.03)
    assert abs(math.remainder(kf.value_at(2.0) - (math.pi + 0.3), 2 * math.pi)) < 0.02


def test_range_may_start_after_bearing_and_reset_clears() -> None:
    f = TargetFilter()
    f.update(0.0, 0.3, None)
    est = f.estimate(0.0)
    assert est is not None and est.range_m is None
    f.update(0.1, 0.3, 9.0)
    est = f.estimate(0.1)
    assert est is not None and est.range_m == pytest.approx(9.0)
    f.reset()
    assert f.estimate(0.2) is None
