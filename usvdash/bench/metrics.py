"""One-pass tracking metrics with pytracking's rules (the maritime benchmark paper's analysis code).

Rules (pytracking ``analysis/extract_results.py``, ``calc_seq_err_robust``):

* boxes are ``[x, y, w, h]``; centre ``c = (x, y) + 0.5 ((w, h) - 1)``;
  IoU ``= |A ∩ B| / (|A| + |B| - |A ∩ B|)`` (continuous);
  centre error ``e = ||c_pred - c_gt||``; normalized ``e_n = ||(c_pred - c_gt) / (w_gt, h_gt)||``.
* predictions: NaN or negative size is an error; a zero-size box takes the previous prediction
  (cascading, before the first frame is replaced); extra rows are cut, missing rows padded with
  zeros; frame 0 is set to the ground truth and counted.
* a ground-truth frame is valid when ``w > 0`` and ``h > 0`` (pytracking checks only the size)
  and the target is visible where the layout says.
* curves per sequence, hits / frames, with IoU thresholds ``0, 0.05, ..., 1`` (success: ``IoU > t``),
  centre thresholds ``0..50`` px and normalized ``0, 0.01, ..., 0.5`` (hit: ``e <= t``);
  curves are averaged with equal weight per sequence, times 100.
* AUC = mean of the 21-point success curve; OP50, OP75 = success at 0.50, 0.75;
  Precision = precision at 20 px; Normalized Precision = normalized curve at 0.20.

The absent-frame rule (``absent=``) decides frames whose ground truth is invalid:
  ``pytracking`` (default): IoU = -1 and e = inf (they fail) but e_n = -1, which *counts as a hit*
  (pytracking's quirk); all frames in the denominator.
  ``fail``: they fail all three curves (LaSOT toolkit).
  ``exclude``: they leave numerator and denominator (scored on visible frames only).

GOT-10k's experiment (``got10k_scores``) differs on purpose: IoUs are pooled over all frames of
all sequences, frame 0 is dropped, only visible frames count, boxes are clipped to the image when
its size is known; AO = mean IoU, SR_t = share of IoU > t.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

AbsentRule = Literal["pytracking", "fail", "exclude"]
ABSENT_RULES: tuple[str, ...] = ("pytracking", "fail", "exclude")
IOU_THRESHOLDS = np.arange(21) * 0.05
CENTER_THRESHOLDS_PX = np.arange(51, dtype=np.float64)
NORM_THRESHOLDS = np.arange(51, dtype=np.float64) / 100.0


class MetricInputError(ValueError):
    """Predictions that the rules refuse (NaN, negative size)."""


@dataclass(frozen=True, eq=False)
class Curves:
    """Per-sequence curves (fractions 0..1): success ``(S, 21)``, precision and normalized ``(S, 51)``."""

    names: tuple[str, ...]
    success: np.ndarray
    precision: np.ndarray
    norm_precision: np.ndarray
    frames: np.ndarray  # (S,) frames counted per sequence

    def subset(self, names: Sequence[str]) -> Curves:
        index = [self.names.index(n) for n in names]
        return Curves(tuple(names), self.success[index], self.precision[index],
                      self.norm_precision[index], self.frames[index])


@dataclass(frozen=True)
class Summary:
    """Paper-style figures in percent, and the mean curves (percent) they come from."""

    auc: float
    op50: float
    op75: float
    precision: float
    norm_precision: float
    frames: int
    success_curve: tuple[float, ...]
    precision_curve: tuple[float, ...]
    norm_precision_curve: tuple[float, ...]


def prepare_predictions(pred: np.ndarray, gt: np.ndarray, name: str = "sequence") -> np.ndarray:
    """Apply pytracking's prediction rules (see module docstring); returns a new ``(N, 4)`` array."""
    pred = np.array(pred, dtype=np.float64, copy=True).reshape(-1, 4)
    if np.isnan(pred).any():
        row = int(np.argwhere(np.isnan(pred))[0, 0])
        raise MetricInputError(f"{name}: prediction row {row + 1} is NaN; NaN is not a valid result")
    if (pred[:, 2:] < 0).any():
        row = int(np.argwhere(pred[:, 2:] < 0)[0, 0])
        raise MetricInputError(f"{name}: prediction row {row + 1} has a negative size {pred[row].tolist()}")
    zero = (pred[:, 2:] == 0).any(axis=1)
    zero[0] = False
    if zero.any():  # forward fill from the last box with a size (frame 0 taken as it is)
        source = np.where(zero, 0, np.arange(len(pred)))
        pred = pred[np.maximum.accumulate(source)]
    n = len(gt)
    if len(pred) > n:
        pred = pred[:n]
    elif len(pred) < n:
        pred = np.vstack([pred, np.zeros((n - len(pred), 4))])
    pred[0] = gt[0]
    return pred


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise continuous IoU of ``x, y, w, h`` boxes; 0 where the union is empty.

    Clipped to [0, 1]: ``(x + w) - x`` need not equal ``w`` in floating point, so an exact match
    (frame 0) can come out as ``1 + 2e-16`` and would pass the ``IoU > 1.0`` threshold.
    """
    ix = np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    iy = np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return np.clip(out, 0.0, 1.0)


def center_errors(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre error in px and normalized by the ground-truth size (inf where that size is 0)."""
    d = (pred[:, :2] + 0.5 * (pred[:, 2:] - 1.0)) - (gt[:, :2] + 0.5 * (gt[:, 2:] - 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        dn = d / gt[:, 2:]
    return np.hypot(d[:, 0], d[:, 1]), np.hypot(dn[:, 0], dn[:, 1])


def _hits_greater(values: np.ndarray, thr: np.ndarray, seg: np.ndarray, n_seg: int) -> np.ndarray:
    """Per segment, how many ``values > thr[j]`` for each j, in O(N) (bincount of bin indices)."""
    k = np.searchsorted(thr, values, side="left")  # = number of thresholds strictly below the value
    t = len(thr)
    hist = np.bincount(seg * (t + 1) + k, minlength=n_seg * (t + 1)).reshape(n_seg, t + 1)
    tail = np.cumsum(hist[:, ::-1], axis=1)[:, ::-1]  # tail[:, j] = #(k >= j)
    return tail[:, 1:]


def _hits_less_equal(values: np.ndarray, thr: np.ndarray, seg: np.ndarray, n_seg: int) -> np.ndarray:
    """Per segment, how many ``values <= thr[j]`` for each j."""
    k = np.searchsorted(thr, values, side="left")
    t = len(thr)
    hist = np.bincount(seg * (t + 1) + k, minlength=n_seg * (t + 1)).reshape(n_seg, t + 1)
    return np.cumsum(hist, axis=1)[:, :t]


def score_sequences(
    names: Sequence[str],
    preds: Sequence[np.ndarray],
    gts: Sequence[np.ndarray],
    visibles: Sequence[np.ndarray | None] | None = None,
    *,
    absent: AbsentRule = "pytracking",
) -> Curves:
    """Success, precision and normalized-precision curves per sequence, in one vectorised pass.

    Args:
        names: sequence names, one per entry of ``preds``/``gts``.
        preds: raw predictions ``(M, 4)`` per sequence (rules applied here).
        gts: ground truth ``(N, 4)`` per sequence.
        visibles: ``(N,)`` bool per sequence or None (all visible).
        absent: the absent-frame rule (module docstring).
    """
    if absent not in ABSENT_RULES:
        raise ValueError(f"absent rule '{absent}' unknown; choose one of: {', '.join(ABSENT_RULES)}")
    visibles = visibles if visibles is not None else [None] * len(gts)
    n_seg = len(gts)
    lengths = np.array([len(g) for g in gts], dtype=np.int64)
    if n_seg == 0 or lengths.min(initial=1) <= 0:
        raise MetricInputError("every sequence needs at least one ground-truth frame")
    pred = np.concatenate([prepare_predictions(p, g, n) for n, p, g in zip(names, preds, gts, strict=True)])
    gt = np.concatenate([np.asarray(g, dtype=np.float64).reshape(-1, 4) for g in gts])
    if np.isnan(gt).any():
        raise MetricInputError("ground truth holds NaN; readers turn absent frames into zero rows")
    vis = np.concatenate([np.ones(len(g), bool) if v is None else np.asarray(v, bool)
                          for g, v in zip(gts, visibles, strict=True)])
    valid = (gt[:, 2] > 0) & (gt[:, 3] > 0) & vis
    seg = np.repeat(np.arange(n_seg), lengths)

    overlap = iou(pred, gt)
    err, err_n = center_errors(pred, gt)
    overlap[~valid] = -1.0
    err[~valid] = np.inf
    err_n[~valid] = -1.0 if absent == "pytracking" else np.inf
    if absent == "exclude":
        seg, overlap, err, err_n = seg[valid], overlap[valid], err[valid], err_n[valid]
    counted = np.bincount(seg, minlength=n_seg).astype(np.float64)
    if (counted <= 0).any():
        empty = [names[int(i)] for i in np.flatnonzero(counted <= 0)]
        raise MetricInputError(f"no valid ground-truth frames to score in: {', '.join(empty)}")
    denom = counted[:, None]
    return Curves(
        tuple(names),
        _hits_greater(overlap, IOU_THRESHOLDS, seg, n_seg) / denom,
        _hits_less_equal(err, CENTER_THRESHOLDS_PX, seg, n_seg) / denom,
        _hits_less_equal(err_n, NORM_THRESHOLDS, seg, n_seg) / denom,
        counted.astype(np.int64),
    )


def summarize(curves: Curves) -> Summary:
    """Equal-weight mean over sequences, in percent: AUC, OP50, OP75, Precision@20px, NPrec@0.2."""
    s = curves.success.mean(axis=0) * 100.0
    p = curves.precision.mean(axis=0) * 100.0
    n = curves.norm_precision.mean(axis=0) * 100.0
    return Summary(float(s.mean()), float(s[10]), float(s[15]), float(p[20]), float(n[20]),
                   int(curves.frames.sum()), tuple(s.tolist()), tuple(p.tolist()), tuple(n.tolist()))


def by_condition(curves: Curves, tags: Mapping[str, Mapping[str, str]]) -> dict[str, dict[str, Summary]]:
    """``{tag key: {tag value: Summary over the sequences with that tag}}`` (e.g. visibility: fog).

    A comma-separated value (``conditions: fog,glare``) puts the sequence in each group.
    """
    groups: dict[str, dict[str, list[str]]] = {}
    for name in curves.names:
        for key, value in tags.get(name, {}).items():
            for part in (v.strip() for v in value.split(",")):
                if part:
                    groups.setdefault(key, {}).setdefault(part, []).append(name)
    return {key: {value: summarize(curves.subset(members)) for value, members in sorted(values.items())}
            for key, values in sorted(groups.items())}


def got10k_scores(
    preds: Sequence[np.ndarray],
    gts: Sequence[np.ndarray],
    visibles: Sequence[np.ndarray | None] | None = None,
    resolutions: Sequence[tuple[int, int] | None] | None = None,
) -> dict[str, float]:
    """GOT-10k AO, SR0.5 and SR0.75 in percent: IoUs pooled over frames 1.. of every sequence.

    Follows got10k-toolkit: frame 0 dropped, frames with the target hidden dropped, boxes clipped
    to ``(0, 0, W, H)`` when the resolution is known, IoU clipped to [0, 1].
    """
    visibles = visibles if visibles is not None else [None] * len(gts)
    resolutions = resolutions if resolutions is not None else [None] * len(gts)
    pooled = []
    for p, g, v, res in zip(preds, gts, visibles, resolutions, strict=True):
        g = np.asarray(g, dtype=np.float64).reshape(-1, 4)
        p = np.asarray(p, dtype=np.float64).reshape(-1, 4)[: len(g)]
        p = np.vstack([p, np.zeros((len(g) - len(p), 4))]) if len(p) < len(g) else p
        p, g = np.nan_to_num(p[1:]), g[1:].copy()
        if res is not None:
            p, g = _clip_to_image(p, res), _clip_to_image(g, res)
        keep = np.ones(len(g), bool) if v is None else np.asarray(v, bool)[1:]
        pooled.append(np.clip(iou(p, g), 0.0, 1.0)[keep])
    ious = np.concatenate(pooled) if pooled else np.zeros(0)
    if ious.size == 0:
        return {"ao": 0.0, "sr50": 0.0, "sr75": 0.0}
    return {"ao": float(ious.mean() * 100), "sr50": float((ious > 0.5).mean() * 100),
            "sr75": float((ious > 0.75).mean() * 100)}


def _clip_to_image(boxes: np.ndarray, resolution: tuple[int, int]) -> np.ndarray:
    w_px, h_px = resolution
    out = boxes.copy()
    out[:, 0] = np.clip(out[:, 0], 0, w_px)
    out[:, 1] = np.clip(out[:, 1], 0, h_px)
    out[:, 2] = np.clip(out[:, 2], 0, w_px - out[:, 0])
    out[:, 3] = np.clip(out[:, 3], 0, h_px - out[:, 1])
    return out
