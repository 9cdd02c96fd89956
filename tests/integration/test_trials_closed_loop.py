"""Closed loop on the simulator with the oracle tracker, through the live loop core.

Thresholds are the figures measured on this code (seed 0, 80 s) with a stated margin, so a
regression shows: measured calm, line and triangle, every controller: in view 100 %, range RMS
after 20 s 0.008-0.271 m, closest approach 7.24-7.99 m; storm triangle: RMS 0.352-0.384 m,
closest 6.72-6.81 m, no loss, no supervisor hold. Margins: RMS <= 0.45 m calm / 0.55 m storm
(about +0.17 m), closest >= 6.8 m calm / 6.3 m storm (about -0.45 m), in view >= 99 %.
(The full 120 s x 3 seeds grid runs through ``usvdash trial``; these use seed 0 and 80 s,
which covers the approach and the triangle's first three corners.)
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from usvdash.config import load_settings
from usvdash.trials import MetricOptions, TrialSpec, compute_metrics, run_one

SETTINGS = load_settings()
D_STAR = SETTINGS.pipeline.guidance.standoff_m


@cache
def oracle_run(scenario: str, sea: str, controller: str, seed: int = 0) -> dict[str, np.ndarray]:
    return run_one(TrialSpec(scenario, sea, controller, "oracle", seed, 80.0), SETTINGS)


@pytest.mark.parametrize("scenario", ["line", "triangle"])
@pytest.mark.parametrize("controller", ["pid", "smc", "lqr"])
def test_calm_sea_keeps_target_in_view_at_standoff(scenario: str, controller: str) -> None:
    series = oracle_run(scenario, "calm", controller)
    m = compute_metrics(series, MetricOptions(lock_s=20.0))
    assert m["in_view_pct"] >= 99.0
    assert m["range_rms_m"] <= 0.45
    assert m["min_distance_m"] >= 6.8
    assert m["faults"] == 0 and m["holds"] == 0
    # It really chased: the target moved and the USV ended near the stand-off behind it.
    end = np.hypot(series["ctl_tx"][-1] - series["ctl_x"][-1], series["ctl_ty"][-1] - series["ctl_y"][-1])
    assert abs(end - D_STAR) < 2.0 and series["ctl_x"].max() > 20.0


@pytest.mark.parametrize("controller", ["pid", "smc", "lqr"])
def test_storm_finishes_without_losing_the_target_over_2_s(controller: str) -> None:
    series = oracle_run("triangle", "storm", controller)
    m = compute_metrics(series)
    assert m["max_loss_s"] == 0.0 and m["holds"] == 0
    assert m["range_rms_m"] <= 0.55
    assert m["min_distance_m"] >= 6.3
    assert np.all(np.isfinite(series["ctl_left"])) and np.all(np.isfinite(series["ctl_right"]))
    # The storm is real: waves move the image (pixel error) and wind costs thrust. (The heading
    # error no longer tells: with integral action and the turn feed-forward the LQR holds the
    # heading about as well in the storm as in calm water.)
    calm = compute_metrics(oracle_run("triangle", "calm", controller))
    assert m["pixel_iae_px_s"] > 1.3 * calm["pixel_iae_px_s"]
    assert m["energy_n_s"] > 1.05 * calm["energy_n_s"]


def test_same_seed_same_run() -> None:
    spec = TrialSpec("evasive", "moderate", "lqr", "oracle", 3, 6.0)
    a, b = run_one(spec, SETTINGS), run_one(spec, SETTINGS)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_paper_speed_law_does_not_hold_the_standoff() -> None:
    """The published law asks for u_max at d = d*, so the boat closes in far past the stand-off."""
    paper = SETTINGS.model_copy(deep=True)
    paper.pipeline.guidance.speed_law = "paper"
    m = compute_metrics(run_one(TrialSpec("line", "calm", "pid", "oracle", 0, 40.0), paper))
    assert m["min_distance_m"] < 0.75 * D_STAR


def test_rendered_frames_with_a_real_tracker() -> None:
    """A non-oracle tracker gets rendered frames, initialised on the first frame's truth box."""
    series = run_one(TrialSpec("line", "calm", "pid", "kcf", 0, 4.0), SETTINGS)
    m = compute_metrics(series, MetricOptions(lock_s=0.0))
    assert len(series["cam_t"]) == pytest.approx(4.0 * SETTINGS.sim.camera.fps, abs=2)
    assert m["in_view_pct"] >= 95.0 and m["track_losses"] <= 1
