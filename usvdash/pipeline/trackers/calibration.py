"""One meaning of ``score``: each family's confidence mapped to P(IoU > 0.5) (isotonic regression).

What is mapped is the *relative* score: the raw score over the track's own reference, the median of
the raw scores of its first ``REFERENCE_FRAMES`` updates (of those seen so far before then), clipped
to [0, 2]. A tracker's raw peak depends on the scene as much as on whether it is right: LightFC's is
lower on real water than on our renders, so tables of the raw score fitted on synthetic data said
"probably lost" on frames it had right (ECE 0.56 on the real dev set). Against the track's own first
second the drop on a loss is what counts, and that transfers (docs/trackers.md has the figures).
The reference assumes the operator's pick is on the target for its first second; a pick that does not
stand out from the water around it (``pick.py``) is capped at ``NOT_A_TARGET_SCORE`` instead, since its
first second is no target's, until the tracker's box itself stands out (a loose pick it has centred).

The map is fitted offline on synthetic sequences with ground truth, hidden stretches included
(``bench/fit_calibration.py``), by isotonic regression (scipy's pool-adjacent-violators): the
non-decreasing step function ``f`` minimising ``sum_i (f(x_i) - y_i)^2`` with ``y_i = [IoU_i > 0.5]``.
It is stored as knots (block-mean relative score, block hit rate) and applied by linear interpolation
between knots, constant outside them. ``make_tracker`` wraps every tracker whose family has a table
in ``Calibrated`` (``calibrated(name, tracker)``; ``make_tracker(..., calibrated=False)`` and the
bench's ``name@calibrated=false`` keep the raw score), so the shared loss detector's ``min_score``,
the page's "doubtful" and the supervisor read one probability whatever the tracker. Trackers without
a confidence keep ``NO_SCORE``. The raw score stays readable as ``raw_score``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from usvdash.pipeline.trackers.base import NO_SCORE, Tracker
from usvdash.pipeline.trackers.pick import MIN_PICK_CONTRAST, NOT_A_TARGET_SCORE, pick_contrast
from usvdash.types import Box, TrackResult

Table = tuple[tuple[float, ...], tuple[float, ...]]
SETTLED_UPDATES = 10
"""A capped track whose box stands out this many updates in a row (a third of a second at 30 fps) was
a loose pick on a target after all (``Calibrated._recheck_pick``)."""
SETTLED_AREA_RATIO = 2.0
"""... if its area is within this factor of the pick's."""

REFERENCE_FRAMES = 30
"""Updates after init whose raw scores make the track's reference (1 s at 30 fps)."""

# Fitted on 8 synthetic sequences x 150 frames at 640 x 480 (``usvdash dataset synth --seed 14``), the
# target painted over on frames 50-79 of each (bench/make_occlusion_set.py): 1,192 frames per tracker.
TABLES: dict[str, Table] = {
    "lightfc": (
        (0.267, 0.6005, 0.7411, 0.8408, 0.8885, 0.8956, 0.9006, 0.9976),
        (0.0, 0.0345, 0.1463, 0.2652, 0.2941, 0.3636, 0.8889, 1.0),
    ),
    "nanotrack": (
        (0.6905, 0.9465, 0.9773, 0.9856, 0.9889, 0.9968, 0.9988, 0.9992, 0.9994, 0.9997, 0.9998, 1.0, 1.0005),
        (0.0, 0.0127, 0.0161, 0.2143, 0.5, 0.6064, 0.6552, 0.8382, 0.9, 0.9143, 0.9474, 0.9829, 1.0),
    ),
    "nanotrack-sea": (
        (0.1861, 0.3469, 0.4251, 0.4662, 0.4976, 0.5125, 0.5541, 0.5915, 0.6693, 0.9795, 1.1938),
        (0.0, 0.04, 0.25, 0.4, 0.5, 0.6667, 0.75, 0.8571, 0.9231, 0.9963, 1.0),
    ),
    "nanotrack@engine=onnxruntime": (
        (0.163, 0.4175, 0.6804, 0.9756),
        (0.0, 0.5, 0.9872, 1.0),
    ),
    "nanotrack3": (
        (0.2604, 0.56, 0.6263, 0.6951, 0.999),
        (0.0, 0.0244, 0.5, 0.7143, 1.0),
    ),
    "siamfc": (
        (0.5845, 0.782, 0.9968, 0.9998, 0.9999, 1.0, 1.0008),
        (0.0, 0.0088, 0.8743, 0.9583, 0.9592, 0.9655, 1.0),
    ),
    "vittrack": (
        (0.1095, 0.5539, 0.9514),
        (0.0, 0.25, 1.0),
    ),
}
"""Registry name -> (relative score knots, P(IoU > 0.5) at them); written by bench/fit_calibration.py."""


def isotonic_fit(scores: np.ndarray, hits: np.ndarray, *, max_knots: int = 24) -> Table:
    """Knots of the isotonic (non-decreasing) regression of ``hits`` (0/1) on ``scores``: one knot per
    block of scipy's pool-adjacent-violators solution, (block-mean score, block hit rate)."""
    from scipy.optimize import isotonic_regression  # offline fitting only: not at the live core's import

    order = np.argsort(scores, kind="stable")
    s, y = np.asarray(scores, float)[order], np.asarray(hits, float)[order]
    fit = isotonic_regression(y)
    starts = fit.blocks[:-1]
    xs, ps = np.add.reduceat(s, starts) / np.diff(fit.blocks), fit.x[starts]
    if len(xs) > max_knots:  # keep the table short: sample the curve at quantiles of the blocks
        idx = np.unique(np.linspace(0, len(xs) - 1, max_knots).round().astype(int))
        xs, ps = xs[idx], ps[idx]
    return tuple(round(float(v), 4) for v in xs), tuple(round(float(v), 4) for v in ps)


def apply(table: Table, relative: float) -> float:
    """P(IoU > 0.5) for a relative score; ``NO_SCORE`` stays ``NO_SCORE``."""
    if relative < 0:
        return NO_SCORE
    return float(np.interp(relative, table[0], table[1]))


class ScoreReference:
    """The track's reference score and the relative score of each update (module docstring)."""

    def __init__(self, frames: int = REFERENCE_FRAMES) -> None:
        self.frames = frames
        self._first: list[float] = []
        self.reference = float("nan")

    def relative(self, raw: float) -> float:
        """``raw`` over the reference (taking ``raw`` into it while it is still being formed), in [0, 2];
        ``NO_SCORE`` for a tracker without a confidence."""
        if raw < 0:
            return NO_SCORE
        if len(self._first) < self.frames:
            self._first.append(raw)
            self.reference = float(np.median(self._first))
        return min(max(raw / max(self.reference, 1e-6), 0.0), 2.0)


def relative_scores(raw: np.ndarray) -> np.ndarray:
    """The relative scores of one track's raw scores in update order (for fitting and checks)."""
    reference = ScoreReference()
    return np.array([reference.relative(float(v)) for v in raw])


class Calibrated:
    """A tracker whose ``score`` is calibrated; every other attribute is the wrapped tracker's."""

    def __init__(self, tracker: Tracker, table: Table) -> None:
        self.tracker = tracker
        self.table = table
        self.raw_score = NO_SCORE
        self.pick_contrast = float("inf")
        """``pick.pick_contrast`` of the operator's pick; under ``MIN_PICK_CONTRAST`` the score is capped."""
        self._standing_out = 0
        """Updates in a row in which a capped track's box stood out (``_recheck_pick``)."""
        self._pick_area = 1.0
        self._reference = ScoreReference()

    def init(self, frame: np.ndarray, box: Box) -> None:
        self.tracker.init(frame, box)
        self._reference = ScoreReference()
        self.pick_contrast = pick_contrast(frame, box)
        self._standing_out = 0
        self._pick_area = max(box.area, 1.0)

    def restart(self, frame: np.ndarray, box: Box) -> None:
        """``init`` on the same target found again (the live core's re-aim): the reference stays the
        operator's pick's, so a restart on the wrong thing does not make its own score look right (nor a
        restart on the boat make a pick on the water look like one: ``pick_contrast`` stays the pick's)."""
        self.tracker.init(frame, box)

    def update(self, frame: np.ndarray) -> TrackResult:
        result = self.tracker.update(frame)
        self.raw_score = result.score
        if self.pick_contrast < MIN_PICK_CONTRAST:
            self._recheck_pick(frame, result.box)
        score = apply(self.table, self._reference.relative(result.score))
        if score >= 0 and self.pick_contrast < MIN_PICK_CONTRAST:
            score = min(score, NOT_A_TARGET_SCORE)
        return TrackResult(result.box, score, result.ok)

    def _recheck_pick(self, frame: np.ndarray, box: Box | None) -> None:
        """A loose or lagging pick the tracker has since centred on something that stands out (for
        ``SETTLED_UPDATES`` updates in a row) counts as picked there: the cap goes and the reference
        starts again from that box. A pick on open water stays on open water, and stays capped; a box
        that has grown or shrunk past ``SETTLED_AREA_RATIO`` (one swelling over the horizon to take the
        boat in) is no centred pick."""
        settled = box is not None and 1 / SETTLED_AREA_RATIO <= box.area / self._pick_area <= SETTLED_AREA_RATIO
        contrast = pick_contrast(frame, box) if settled and box is not None else 0.0
        self._standing_out = self._standing_out + 1 if contrast >= MIN_PICK_CONTRAST else 0
        if self._standing_out >= SETTLED_UPDATES:
            self.pick_contrast = contrast
            self._reference = ScoreReference()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.tracker, name)


def table_key(name: str, params: dict[str, Any] | None = None) -> str:
    """The ``TABLES`` key of a tracker: the score's meaning depends on the engine (cv2.TrackerNano vs
    usvdash's own decode), so ``nanotrack`` with ``engine`` set is ``nanotrack@engine=...``."""
    params = params or {}
    return f"{name}@engine={params['engine']}" if "engine" in params else name


def calibrated(name: str, tracker: Tracker, params: dict[str, Any] | None = None) -> Tracker:
    """``tracker`` wrapped in ``Calibrated`` when ``name`` (with its ``params``) has a table, else unchanged."""
    table = TABLES.get(table_key(name, params))
    return Calibrated(tracker, table) if table is not None else tracker
