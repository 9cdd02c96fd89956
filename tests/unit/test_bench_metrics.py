"""Metrics: agreement with the got10k toolkit, and one hand-computed case per pytracking rule."""

from __future__ import annotations

import numpy as np
import pytest
from got10k.experiments.otb import ExperimentOTB
from got10k.utils.metrics import center_error, rect_iou
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.bench.metrics import (
    CENTER_THRESHOLDS_PX,
    IOU_THRESHOLDS,
    NORM_THRESHOLDS,
    MetricInputError,
    by_condition,
    got10k_scores,
    iou,
    prepare_predictions,
    score_sequences,
    summarize,
)


def _random_sequences(seed: int, n_seq: int = 6, n: int = 150) -> tuple[list, list]:
    rng = np.random.default_rng(seed)
    preds, gts = [], []
    for _ in range(n_seq):
        gt = np.c_[rng.uniform(0, 600, (n, 2)), rng.uniform(8, 120, (n, 2))]
        pred = gt + rng.normal(0, 12, (n, 4)) * rng.uniform(0.2, 3.0)
        pred[:, 2:] = np.abs(pred[:, 2:]) + 1.0
        preds.append(pred)
        gts.append(gt)
    return preds, gts


def _got10k_otb(preds: list, gts: list) -> tuple[float, float]:
    """got10k's OTB experiment on the same predictions: its metric functions and curve code."""
    exp = ExperimentOTB.__new__(ExperimentOTB)  # no data set download: only the scoring methods
    exp.nbins_iou, exp.nbins_ce = 21, 51
    succ, prec = [], []
    for pred, gt in zip(preds, gts, strict=True):
        boxes = pred.copy()
        boxes[0] = gt[0]
        ious, errors = exp._calc_metrics(boxes, gt)
        s, p = exp._calc_curves(ious, errors)
        succ.append(s)
        prec.append(p)
    succ_curve, prec_curve = np.mean(succ, axis=0), np.mean(prec, axis=0)
    return float(np.mean(succ_curve) * 100), float(prec_curve[20] * 100)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_auc_and_precision_agree_with_got10k_otb_experiment(seed: int) -> None:
    preds, gts = _random_sequences(seed)
    summary = summarize(score_sequences([str(i) for i in range(len(gts))], preds, gts))
    auc, precision = _got10k_otb(preds, gts)
    assert summary.auc == pytest.approx(auc, abs=1e-6)
    assert summary.precision == pytest.approx(precision, abs=1e-6)
    assert 5 < summary.auc < 95  # a case where the curves are not trivially 0 or 1


def test_iou_and_center_error_match_got10k_functions() -> None:
    preds, gts = _random_sequences(3, n_seq=1, n=500)
    assert np.allclose(iou(preds[0], gts[0]), rect_iou(preds[0].copy(), gts[0].copy()), atol=1e-12)
    d = (preds[0][:, :2] + 0.5 * (preds[0][:, 2:] - 1)) - (gts[0][:, :2] + 0.5 * (gts[0][:, 2:] - 1))
    assert np.allclose(np.hypot(d[:, 0], d[:, 1]), center_error(preds[0], gts[0]))


def test_ao_and_sr_agree_with_got10k_evaluate() -> None:
    preds, gts = _random_sequences(4)
    pooled = np.concatenate([rect_iou(p[1:].copy(), g[1:].copy()) for p, g in zip(preds, gts, strict=True)])
    ours = got10k_scores(preds, gts)
    assert ours["ao"] == pytest.approx(np.mean(pooled) * 100, abs=1e-9)
    assert ours["sr50"] == pytest.approx(np.mean(pooled > 0.5) * 100, abs=1e-9)
    assert ours["sr75"] == pytest.approx(np.mean(pooled > 0.75) * 100, abs=1e-9)


def test_first_frame_is_ground_truth_and_counted() -> None:
    gt = np.array([[10, 10, 10, 10], [10, 10, 10, 10]], float)
    pred = np.array([[500, 500, 5, 5], [100, 100, 10, 10]], float)  # both frames far off
    c = score_sequences(["s"], [pred], [gt])
    assert c.success[0, 0] == 0.5  # frame 0 counted as a hit, frame 1 a miss, over 2 frames
    assert c.success[0, 20] == 0.0  # IoU 1.0 is not > 1.0
    assert c.precision[0, 0] == 0.5


def test_invalid_ground_truth_rules() -> None:
    gt = np.array([[10, 10, 10, 10], [0, 0, 0, 0], [10, 10, 10, 10], [10, 10, 10, 10]], float)
    pred = np.array([[10, 10, 10, 10], [10, 10, 10, 10], [10, 10, 10, 10], [300, 300, 10, 10]], float)
    py = score_sequences(["s"], [pred], [gt], absent="pytracking")
    # 4 frames: 0 and 2 hit, 1 is invalid (fails IoU and pixels), 3 misses.
    assert py.success[0, 10] == pytest.approx(2 / 4)
    assert py.precision[0, 20] == pytest.approx(2 / 4)
    assert py.norm_precision[0, 20] == pytest.approx(3 / 4)  # pytracking's quirk: e_n = -1 is a hit
    fail = score_sequences(["s"], [pred], [gt], absent="fail")
    assert fail.norm_precision[0, 20] == pytest.approx(2 / 4)
    excl = score_sequences(["s"], [pred], [gt], absent="exclude")
    assert excl.success[0, 10] == pytest.approx(2 / 3) and excl.frames[0] == 3
    # An invisible target (LaSOT/GOT-10k labels) with a positive-size box is invalid too.
    vis = np.array([True, True, False, True])
    gt2 = np.tile([10.0, 10, 10, 10], (4, 1))
    c = score_sequences(["s"], [pred], [gt2], [vis])
    assert c.success[0, 10] == pytest.approx(2 / 4)


def test_zero_size_prediction_reuses_previous_box() -> None:
    gt = np.tile([10.0, 10, 20, 20], (4, 1))
    pred = np.array([[0, 0, 0, 0], [10, 10, 20, 20], [50, 50, 0, 0], [60, 60, 20, 0]], float)
    fixed = prepare_predictions(pred, gt)
    assert fixed[2].tolist() == [10, 10, 20, 20] and fixed[3].tolist() == [10, 10, 20, 20]
    assert score_sequences(["s"], [pred], [gt]).success[0, 19] == 1.0  # all four IoU = 1 > 0.95
    # A zero box right after frame 0 copies the raw frame-0 prediction (taken before the reset).
    early = prepare_predictions(np.array([[1, 1, 0, 0], [5, 5, 0, 0]], float), gt[:2])
    assert early[1].tolist() == [1, 1, 0, 0] and early[0].tolist() == [10, 10, 20, 20]


def test_nan_and_negative_predictions_are_errors() -> None:
    gt = np.tile([10.0, 10, 20, 20], (3, 1))
    with pytest.raises(MetricInputError, match="row 2 is NaN"):
        score_sequences(["s"], [np.array([[1, 1, 1, 1], [np.nan, 1, 1, 1], [1, 1, 1, 1]])], [gt])
    with pytest.raises(MetricInputError, match="negative size"):
        prepare_predictions(np.array([[1, 1, 1, 1], [1, 1, -3, 1]], float), gt)


def test_missing_rows_padded_with_zeros_and_extra_rows_cut() -> None:
    gt = np.tile([10.0, 10, 20, 20], (4, 1))
    short = prepare_predictions(np.tile([10.0, 10, 20, 20], (2, 1)), gt)
    assert short.shape == (4, 4) and short[2:].tolist() == [[0, 0, 0, 0]] * 2
    c = score_sequences(["s"], [np.tile([10.0, 10, 20, 20], (2, 1))], [gt])
    assert c.success[0, 0] == 0.5  # padded frames fail (the zero fill happens after the reuse rule)
    assert prepare_predictions(np.tile([1.0, 1, 2, 2], (9, 1)), gt).shape == (4, 4)


def test_normalized_error_uses_ground_truth_size() -> None:
    gt = np.array([[0, 0, 10, 100], [0, 0, 10, 100]], float)
    pred = np.array([[0, 0, 10, 100], [1.5, 0, 10, 100]], float)  # 1.5 px right = 0.15 widths
    c = score_sequences(["s"], [pred], [gt])
    assert c.norm_precision[0, 14] == 0.5 and c.norm_precision[0, 15] == 1.0
    assert c.precision[0, 1] == 0.5 and c.precision[0, 2] == 1.0


def test_sequences_weigh_equally_and_percent() -> None:
    gt = [np.tile([0.0, 0, 10, 10], (2, 1)), np.tile([0.0, 0, 10, 10], (8, 1))]
    pred = [np.tile([0.0, 0, 10, 10], (2, 1)), np.tile([100.0, 0, 10, 10], (8, 1))]
    s = summarize(score_sequences(["a", "b"], pred, gt))
    # a: every frame hits; b: only frame 0 -> (1 + 1/8) / 2 at thresholds below 1.
    assert s.op50 == pytest.approx(100 * (1 + 1 / 8) / 2)
    assert s.auc == pytest.approx(100 * (20 / 21) * (1 + 1 / 8) / 2)
    assert s.frames == 10


def test_condition_breakdown_groups_by_tag() -> None:
    gt = [np.tile([0.0, 0, 10, 10], (4, 1))] * 3
    pred = [gt[0], gt[0], np.tile([200.0, 0, 10, 10], (4, 1))]
    c = score_sequences(["a", "b", "c"], pred, gt)
    tags = {"a": {"visibility": "clear"}, "b": {"visibility": "fog"}, "c": {"visibility": "fog"}}
    out = by_condition(c, tags)
    assert set(out["visibility"]) == {"clear", "fog"}
    assert out["visibility"]["clear"].op50 == 100.0
    assert out["visibility"]["fog"].op50 == pytest.approx((100 + 25) / 2)


boxes = st.tuples(st.floats(0, 200), st.floats(0, 200), st.floats(0.5, 80), st.floats(0.5, 80))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(boxes, boxes), min_size=1, max_size=40))
def test_binned_counts_equal_broadcast_comparison(pairs: list) -> None:
    """The O(N) counting equals pytracking's broadcast ``(e[:, None] <= t[None, :]).sum(0)``."""
    gt = np.array([g for g, _ in pairs], float)
    pred = np.array([p for _, p in pairs], float)
    c = score_sequences(["s"], [pred], [gt])
    fixed = prepare_predictions(pred, gt)
    ov = iou(fixed, gt)
    d = (fixed[:, :2] + 0.5 * (fixed[:, 2:] - 1)) - (gt[:, :2] + 0.5 * (gt[:, 2:] - 1))
    e, en = np.hypot(*d.T), np.hypot(*(d / gt[:, 2:]).T)
    n = len(gt)
    assert np.array_equal(c.success[0], (ov[:, None] > IOU_THRESHOLDS).sum(0) / n)
    assert np.array_equal(c.precision[0], (e[:, None] <= CENTER_THRESHOLDS_PX).sum(0) / n)
    assert np.array_equal(c.norm_precision[0], (en[:, None] <= NORM_THRESHOLDS).sum(0) / n)
    assert np.allclose(ov, iou(gt, fixed))  # IoU is symmetric
