"""Score calibration: the isotonic fit, the tables' shape, the track's reference score, and the wrapper
on real frames."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.base import NO_SCORE
from usvdash.pipeline.trackers.calibration import (
    REFERENCE_FRAMES,
    TABLES,
    Calibrated,
    ScoreReference,
    apply,
    calibrated,
    isotonic_fit,
    relative_scores,
)
from usvdash.pipeline.trackers.fusion import Fusion
from usvdash.pipeline.trackers.quick_eval import load_otb, read_frames
from usvdash.types import Box, TrackResult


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
    assert ScoreReference().relative(NO_SCORE) == NO_SCORE


def test_the_reference_is_the_median_of_the_first_frames_only() -> None:
    raw = np.concatenate([np.full(REFERENCE_FRAMES, 0.4), [0.2, 0.1, 0.8, 0.4]])
    rel = relative_scores(raw)
    assert np.allclose(rel[:REFERENCE_FRAMES], 1.0)
    assert rel[REFERENCE_FRAMES:] == pytest.approx([0.5, 0.25, 2.0, 1.0])  # the later ones do not move it
    reference = ScoreReference(frames=3)
    assert [reference.relative(v) for v in (0.9, 0.3, 0.6)] == pytest.approx([1.0, 0.3 / 0.6, 1.0])
    assert reference.relative(5.0) == 2.0 and reference.reference == pytest.approx(0.6)  # clipped at 2


def test_a_low_raw_peak_on_real_water_reads_as_on_target_and_a_hidden_target_as_lost(sequences_dir: Path) -> None:
    """LightFC's raw peak on this real sequence is below the synthetic data's; the calibrated score
    still says "on the target" while it is, drops when the target is painted over, and starts again
    from a new reference on a new init."""
    paths, gt = load_otb(sequences_dir / "wakeboard4")
    frames = list(read_frames(paths[:60]))
    tracker = make_tracker("lightfc")
    assert isinstance(tracker, Calibrated)
    tracker.init(frames[0], Box(*gt[0]))
    seen, raw = [], []
    for frame in frames[1:40]:
        seen.append(tracker.update(frame).score)
        raw.append(tracker.raw_score)
    hidden = []
    for frame, truth in zip(frames[40:50], gt[40:50], strict=True):
        x, y, w, h = (int(v) for v in truth)
        frame = frame.copy()
        frame[max(y - h, 0): y + 2 * h, max(x - w, 0): x + 2 * w] = frame[:20].reshape(-1, 3).mean(axis=0)
        hidden.append(tracker.update(frame).score)
    old_table = ((0.2639, 0.5739, 0.7118, 0.798, 0.8423, 0.8534, 0.9478),  # the raw score's, fitted before
                 (0.0, 0.0333, 0.1429, 0.2622, 0.3056, 0.4286, 1.0))
    assert np.median([apply(old_table, r) for r in raw]) < 0.5  # the raw score's table called it doubtful
    assert np.median(seen) > 0.8, seen
    assert np.median(hidden) < 0.3, hidden
    tracker.init(frames[50], Box(*gt[50]))
    assert tracker.update(frames[51]).score > 0.8


@pytest.mark.parametrize(("name", "params"), [
    ("nanotrack", {}), ("nanotrack", {"engine": "onnxruntime"}), ("nanotrack-sea", {}), ("vittrack", {}),
    ("nanotrack3", {}), ("lightfc", {}), ("siamfc", {}),
])
def test_every_scored_family_is_calibrated_by_default(name: str, params: dict[str, Any]) -> None:
    tracker = make_tracker(name, **params)
    assert isinstance(tracker, Calibrated) and not isinstance(tracker.tracker, Calibrated)
    assert not isinstance(make_tracker(name, calibrated=False, **params), Calibrated)  # the raw score, for fitting


def test_families_without_a_score_and_fusion_members_are_wrapped_as_they_should() -> None:
    assert not isinstance(make_tracker("csrt"), Calibrated)  # no confidence: NO_SCORE stays
    assert not isinstance(calibrated("csrt", make_tracker("csrt", calibrated=False)), Calibrated)
    fusion = make_tracker("fusion")
    assert isinstance(fusion, Fusion)  # not Calibrated: its score is already fused from calibrated members
    assert all(isinstance(m, Calibrated) and not isinstance(m.tracker, Calibrated) for m in fusion.members)


def test_calibrated_must_be_a_boolean() -> None:
    with pytest.raises(ConfigError, match="calibrated must be true or false"):
        make_tracker("csrt", calibrated="yes")  # type: ignore[arg-type]


def test_a_restart_keeps_the_picks_reference_and_an_init_starts_a_new_one() -> None:
    """The live core's re-aim restarts the tracker on the same target: the relative score stays against
    the operator's pick, so a restart on the wrong thing cannot set its own (low) score as the norm."""

    class Scripted:
        """A tracker whose raw score is given per update (the box does not matter here)."""

        def __init__(self) -> None:
            self.raw = iter([0.9] * REFERENCE_FRAMES + [0.3, 0.3, 0.3])

        def init(self, frame: np.ndarray, box: Box) -> None:
            pass

        def update(self, frame: np.ndarray) -> TrackResult:
            return TrackResult(Box(1, 1, 4, 4), next(self.raw), True)

    frame, box = np.zeros((8, 8, 3), np.uint8), Box(1, 1, 4, 4)
    frame[1:5, 1:5] = 255  # something under the box (a pick on nothing is capped: test_trackers_pick.py)
    table = ((0.0, 0.5, 1.0), (0.0, 0.0, 1.0))
    tracker = Calibrated(Scripted(), table)
    tracker.init(frame, box)
    assert all(tracker.update(frame).score == pytest.approx(1.0) for _ in range(REFERENCE_FRAMES))
    tracker.restart(frame, box)
    assert tracker.update(frame).score == pytest.approx(apply(table, 0.3 / 0.9))  # 0.33 of the pick's: lost
    tracker.init(frame, box)
    assert tracker.update(frame).score == pytest.approx(1.0)  # a new pick: a new reference
