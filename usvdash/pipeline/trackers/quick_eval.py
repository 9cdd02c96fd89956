"""A small sequence runner and success AUC, so the tracker tests and benchmark need no bench module.

AUC follows pytracking's analysis rules (REFERENCE.md section 1): the first prediction is set to
the ground truth and counted; a frame succeeds at threshold ``t`` when ``IoU > t`` (strict), for
``t = 0, 0.05, ..., 1``; invalid ground truth (any value <= 0) gets IoU -1 (a failure); a zero-size
prediction is replaced by the previous one; missing predictions are padded with zeros, extra ones cut;
NaN is an error. ``AUC = 100 * mean_t(success(t))``. The full metrics live in ``usvdash.bench``.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

from usvdash.pipeline.trackers.base import Tracker
from usvdash.types import Box


def load_otb(seq_dir: str | Path) -> tuple[list[Path], np.ndarray]:
    """Frame paths and 0-based ``N x 4`` boxes of an OTB-layout sequence (img/, groundtruth_rect.txt)."""
    seq_dir = Path(seq_dir)
    rows = [r for r in (seq_dir / "groundtruth_rect.txt").read_text().splitlines() if r.strip()]
    gt = np.array([[float(v) for v in re.split(r"[,\s]+", r.strip())] for r in rows])
    gt[:, :2] -= 1.0  # OTB is 1-based
    frames = sorted(p for p in (seq_dir / "img").iterdir() if p.suffix.lower() in (".jpg", ".png"))
    return frames[: len(gt)], gt


def read_frames(paths: Sequence[Path], size: tuple[int, int] | None = None) -> Iterator[np.ndarray]:
    """BGR frames, optionally resized to ``size = (width, height)``."""
    for path in paths:
        frame = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if frame is None:
            raise FileNotFoundError(f"cannot read frame {path}")
        yield frame if size is None else cv2.resize(frame, size, interpolation=cv2.INTER_AREA)


def run_sequence(tracker: Tracker, frames: Sequence[np.ndarray], init_box: Box) -> np.ndarray:
    """Init on frame 0, update on the rest; ``N x 4`` predictions (NaN where the box is None)."""
    tracker.init(frames[0], init_box)
    out = [init_box.as_tuple()]
    for frame in frames[1:]:
        box = tracker.update(frame).box
        out.append(box.as_tuple() if box is not None else (np.nan,) * 4)
    return np.array(out, dtype=np.float64)


def iou_xywh(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise continuous IoU of ``N x 4`` boxes."""
    ix = np.clip(np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0, None)
    iy = np.clip(np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0, None)
    inter = ix * iy
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def success_auc(pred: np.ndarray, gt: np.ndarray) -> float:
    """Success AUC in percent under pytracking's rules (see the module docstring).

    ``pred`` rows that are entirely NaN mean "no box" (the tracker returned None) and count as
    zero-size, so the previous prediction is kept, as pytracking does for lost boxes.
    """
    pred = np.array(pred, dtype=np.float64)
    no_box = np.all(np.isnan(pred), axis=1)
    pred[no_box] = 0.0
    if np.isnan(pred).any():
        raise ValueError("predictions contain NaN in a partly filled box")
    n = len(gt)
    pred = np.vstack([pred[:n], np.zeros((max(n - len(pred), 0), 4))])
    pred[0] = gt[0]
    for i in range(1, n):
        if pred[i, 2] <= 0 or pred[i, 3] <= 0:
            pred[i] = pred[i - 1]
    # pytracking's "all four values > 0" on the 1-based file is x, y > -1 in our 0-based boxes.
    valid = np.all(gt[:, 2:] > 0, axis=1) & np.all(gt[:, :2] > -1, axis=1)
    iou = np.where(valid, iou_xywh(pred, gt), -1.0)
    thresholds = np.linspace(0.0, 1.0, 21)
    return float(100.0 * np.mean([(iou > t).mean() for t in thresholds]))
