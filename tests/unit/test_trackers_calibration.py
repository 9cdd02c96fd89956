"""Score calibration: the isotonic fit, the tables' shape, and the wrapper make_tracker applies."""

from __future__ import annotations

import numpy as np
import pytest

from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.base import NO_SCORE
from usvdash.pipeline.trackers.calibration import TABLES, Calibrated, apply, calibrated, isotonic_fit


def test_isotonic_fit_is_monotone_and_matches_hit_rates() -> None:
    rng = np.random.default_rng(3)
    raw = rng.uniform(0, 1, 5000)
    hits = rng.uniform(0, 1, 5000) < raw**2  # true P(hit | s) = s^2
    xs, ps = isotonic_fit(raw, hits)
    assert all(b >= a for a, b in zip(ps, ps[1:], strict=False))
    for s in (0.2, 0.5, 0.8):
        assert apply((xs, ps), s) == pytest.approx(s**2, abs=0.08)


@pytest.mark.parametrize("name", sorted(TABLES))
def test_tables_are_monotone_probabilities(name: str) -> None:
    xs, ps = TABLES[name]
    assert len(xs) == len(ps) >= 2
    assert list(xs) == sorted(xs) and list(ps) == sorted(ps)
    assert 0.0 <= ps[0] and ps[-1] <= 1.0


def test_no_score_stays_no_score() -> None:
    assert apply(TABLES["nanotrack3"], NO_SCORE) == NO_SCORE


@pytest.mark.models
def test_calibrated_wraps_scored_families_only() -> None:
    assert not isinstance(make_tracker("nanotrack3"), Calibrated)  # raw by default
    assert isinstance(calibrated("nanotrack3", make_tracker("nanotrack3")), Calibrated)
    assert not isinstance(calibrated("csrt", make_tracker("csrt")), Calibrated)
    tracker = make_tracker("nanotrack", engine="onnxruntime")
    assert not isinstance(calibrated("nanotrack", tracker, {"engine": "onnxruntime"}), Calibrated)  # no table
