"""Control metrics on series whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvdash.trials.metrics import METRIC_UNITS, MetricOptions, compute_metrics, overshoot_pct, settling_time
from usvdash.trials.report import summarise


def synthetic(n: int = 1000, dt: float = 0.02, bearing_rad: float = 0.1) -> dict[str, np.ndarray]:
    """USV at the origin heading east; target at 10 m, ``bearing_rad`` to the left; d* = 8 m."""
    t = np.arange(n) * dt
    cam_t = t[::2]
    return {
        "ctl_t": t, "ctl_x": np.zeros(n), "ctl_y": np.zeros(n), "ctl_psi": np.zeros(n),
        "ctl_tx": np.full(n, 10 * math.cos(bearing_rad)), "ctl_ty": np.full(n, 10 * math.sin(bearing_rad)),
        "ctl_left": np.where(np.arange(n) % 2 == 0, 10.0, 12.0), "ctl_right": np.full(n, 20.0),
        "ctl_sat": (t >= 10.0).astype(float), "ctl_fault": np.zeros(n),
        "cam_t": cam_t, "cam_px": np.full(len(cam_t), -30.0),
        "cam_vis": np.where(cam_t < 15.0, 0.0, 3.0),
        "cam_mode": np.where((cam_t >= 5.0) & (cam_t < 6.0), 1.0, 0.0),
        "cam_range": np.full(len(cam_t), 10.0), "cam_bearing": np.full(len(cam_t), bearing_rad),
        "meta_standoff_m": np.asarray(8.0), "meta_cam_dt_s": np.asarray(2 * dt),
        "meta_ctl_dt_s": np.asarray(dt), "meta_max_n": np.asarray(50.0),
    }


def test_integrals_thrust_and_counts() -> None:
    m = compute_metrics(synthetic(), MetricOptions(lock_s=0.0))
    assert set(m) == set(METRIC_UNITS)
    assert m["heading_iae_rad_s"] == pytest.approx(0.1 * 20.0)
    assert m["heading_ise_rad2_s"] == pytest.approx(0.01 * 20.0)
    t = np.arange(1000) * 0.02
    assert m["heading_itae_rad_s2"] == pytest.approx(0.1 * t.sum() * 0.02)
    assert m["pixel_iae_px_s"] == pytest.approx(30.0 * 20.0)
    assert m["range_rms_m"] == pytest.approx(2.0)
    assert m["thrust_tv_n"] == pytest.approx(2.0 * 999)
    assert m["energy_n_s"] == pytest.approx((11.0 + 20.0) * 20.0)
    assert m["time_saturated_s"] == pytest.approx(10.0)
    assert m["in_view_pct"] == pytest.approx(75.0)
    assert m["track_losses"] == 1 and m["max_loss_s"] == pytest.approx(1.0)
    assert m["min_distance_m"] == pytest.approx(10.0)


def test_settling_time_of_a_first_order_approach() -> None:
    t = np.arange(0, 30, 0.02)
    err = 7.0 * np.exp(-t / 2.0)
    # 2% of 7 m = 0.14 m; 7 e^{-t/2} = 0.14 at t = 2 ln 50 = 7.82 s.
    assert settling_time(t, err, 0.14, 5.0) == pytest.approx(2 * math.log(50), abs=0.03)
    assert math.isnan(settling_time(t, err + 1.0, 0.14, 5.0))


def test_overshoot_is_relative_to_the_initial_error() -> None:
    t = np.arange(0, 20, 0.01)
    err = 7.0 * np.exp(-0.3 * t) * np.cos(t)
    assert overshoot_pct(err) == pytest.approx(-err.min() / 7.0 * 100, rel=1e-9)
    assert overshoot_pct(7.0 * np.exp(-t)) == 0.0


def test_summary_mean_and_sample_std_skip_nan() -> None:
    rows = [{"scenario": "line", "sea": "calm", "controller": "pid", "tracker": "oracle",
             "metrics": {k: v for k in METRIC_UNITS}} for v in (1.0, 3.0, math.nan)]
    (g,) = summarise(rows)
    assert g["n"] == 3 and g["mean"]["range_rms_m"] == 2.0
    assert g["std"]["range_rms_m"] == pytest.approx(math.sqrt(2.0))


def test_the_verdict_is_scored_against_the_boxs_overlap_with_the_truth() -> None:
    """500 camera frames, the target in view for the first 375 (t < 15 s): the box on it for 300 of
    them, of which 30 called lost; then off it for 200 frames (75 in view, 125 not), of which 50 still
    called tracking, and steered on (2 s at 25 fps)."""
    series = synthetic()
    n = len(series["cam_t"])
    iou = np.where(np.arange(n) < 300, 0.8, 0.0)
    verdict = np.full(n, 3.0)  # lost
    verdict[30:300] = 1.0  # tracking: frames 0-29 on the target are false losses
    verdict[300:350] = 1.0  # tracking on a box off the target: missed losses
    series.update(cam_iou=iou, cam_verdict=verdict)
    m = compute_metrics(series, MetricOptions(lock_s=0.0))
    assert m["box_on_target_pct"] == pytest.approx(300 / 375 * 100)
    assert m["false_loss_pct"] == pytest.approx(30 / 300 * 100)
    assert m["missed_loss_pct"] == pytest.approx(50 / 200 * 100)
    assert m["steered_off_target_s"] == pytest.approx(50 * 0.04)
    assert math.isnan(compute_metrics(synthetic(), MetricOptions(lock_s=0.0))["false_loss_pct"])  # older run files
