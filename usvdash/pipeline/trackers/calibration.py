"""One meaning of ``score``: each family's raw confidence mapped to P(IoU > 0.5) (isotonic regression).

The map is fitted offline on synthetic sequences with ground truth, hidden stretches included
(``bench/fit_calibration.py``), by the pool-adjacent-violators algorithm: the non-decreasing step
function ``f`` minimising ``sum_i (f(s_i) - y_i)^2`` with ``y_i = [IoU_i > 0.5]``. It is stored as
knots (block-mean raw score, block hit rate) and applied by linear interpolation between knots,
constant outside them. ``calibrated(name, tracker)`` wraps a tracker whose family has a table in
``Calibrated`` (``fusion`` does so for its members, the bench with ``name@calibrated=true``);
trackers without a confidence keep ``NO_SCORE``. The raw score stays readable as ``raw_score``.
``make_tracker`` does not wrap by default: on the real-water dev set the synthetic tables turned
frames the trackers had right into false losses for the shared loss detector (nanotrack 0 -> 9.6 %,
vittrack 0.3 -> 3.5 %, lightfc 0.2 -> 45 %), see docs/trackers.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from usvdash.pipeline.trackers.base import NO_SCORE, Tracker
from usvdash.types import Box, TrackResult

Table = tuple[tuple[float, ...], tuple[float, ...]]

# Fitted on 8 synthetic sequences x 150 frames at 640 x 480 (``usvdash dataset synth --seed 14``), the
# target painted over on frames 50-79 of each (bench/make_occlusion_set.py): 1,192 frames per tracker.
TABLES: dict[str, Table] = {
    "lightfc": (
        (0.2639, 0.5739, 0.7118, 0.798, 0.8423, 0.8534, 0.9478),
        (0.0, 0.0333, 0.1429, 0.2622, 0.3056, 0.4286, 1.0),
    ),
    "nanotrack": (
        (0.6862, 0.9403, 0.9712, 0.98, 0.9898, 0.9925, 0.9931, 0.9935, 0.9938, 0.994, 0.9941, 0.9943, 0.9946),
        (0.0, 0.0129, 0.0147, 0.2143, 0.6949, 0.7778, 0.7833, 0.8952, 0.92, 0.9388, 0.9394, 0.9753, 1.0),
    ),
    "nanotrack3": (
        (0.2812, 0.5506, 0.6155, 0.6898, 0.9842),
        (0.0, 0.0244, 0.5, 0.6667, 1.0),
    ),
    "vittrack": (
        (0.0939, 0.4749, 0.805),
        (0.0, 0.3333, 1.0),
    ),
}
"""Registry name -> (raw score knots, P(IoU > 0.5) at them); written by bench/fit_calibration.py."""


def isotonic_fit(scores: np.ndarray, hits: np.ndarray, *, max_knots: int = 24) -> Table:
    """Knots of the isotonic (non-decreasing) regression of ``hits`` (0/1) on ``scores``."""
    order = np.argsort(scores, kind="stable")
    s, y = np.asarray(scores, float)[order], np.asarray(hits, float)[order]
    blocks: list[list[float]] = []  # [sum_y, count, sum_s]
    for si, yi in zip(s, y, strict=True):
        blocks.append([yi, 1.0, si])
        while len(blocks) > 1 and blocks[-2][0] / blocks[-2][1] >= blocks[-1][0] / blocks[-1][1]:
            top = blocks.pop()
            blocks[-1] = [blocks[-1][0] + top[0], blocks[-1][1] + top[1], blocks[-1][2] + top[2]]
    xs = np.array([b[2] / b[1] for b in blocks])
    ps = np.array([b[0] / b[1] for b in blocks])
    if len(xs) > max_knots:  # keep the table short: sample the curve at quantiles of the blocks
        idx = np.unique(np.linspace(0, len(xs) - 1, max_knots).round().astype(int))
        xs, ps = xs[idx], ps[idx]
    return tuple(round(float(v), 4) for v in xs), tuple(round(float(v), 4) for v in ps)


def apply(table: Table, raw: float) -> float:
    """P(IoU > 0.5) for a raw score; ``NO_SCORE`` stays ``NO_SCORE``."""
    if raw < 0:
        return NO_SCORE
    return float(np.interp(raw, table[0], table[1]))


class Calibrated:
    """A tracker whose ``score`` is calibrated; every other attribute is the wrapped tracker's."""

    def __init__(self, tracker: Tracker, table: Table) -> None:
        self.tracker = tracker
        self.table = table
        self.raw_score = NO_SCORE

    def init(self, frame: np.ndarray, box: Box) -> None:
        self.tracker.init(frame, box)

    def update(self, frame: np.ndarray) -> TrackResult:
        result = self.tracker.update(frame)
        self.raw_score = result.score
        return TrackResult(result.box, apply(self.table, result.score), result.ok)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.tracker, name)


def calibrated(name: str, tracker: Tracker, params: dict[str, Any] | None = None) -> Tracker:
    """``tracker`` wrapped in ``Calibrated`` when ``name`` (with its ``params``) has a table, else unchanged.

    The score's meaning depends on the engine (cv2.TrackerNano vs usvdash's own decode), so
    ``nanotrack`` with ``engine`` set is looked up as ``nanotrack@engine=...``.
    """
    params = params or {}
    key = f"{name}@engine={params['engine']}" if "engine" in params else name
    table = TABLES.get(key)
    return Calibrated(tracker, table) if table is not None else tracker
