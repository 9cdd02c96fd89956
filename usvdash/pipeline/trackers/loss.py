"""The shared loss detector, and the motion prediction that re-acquisition searches around.

A track is declared lost when any of these holds (parameters in ``LossParams``):

- the tracker reports failure, has no box, or its score is below ``min_score`` for
  ``bad_frames`` frames in a row (trackers without a score, ``score < 0``, skip the score test);
- more than ``max_outside_fraction`` of the box area lies outside the image;
- the box jumps implausibly against the reference box ``b_ref`` (the last good box while tracking,
  the previous box while lost): a centre step ``||c - c_ref|| > max_jump * sqrt(w_ref h_ref)``, or
  a size ratio ``sqrt(w h / (w_ref h_ref))`` outside ``[1 / max_scale_change, max_scale_change]``;
- the box no longer looks like the target for ``bad_frames`` frames: the similarity
  ``1 - d_B(H, H_ref)`` (Bhattacharyya distance of hue-saturation histograms, ``H_ref`` taken at
  init and blended with rate ``appearance_lr`` from good frames) is below ``min_similarity``.
  This is what catches NanoTrack, whose score stays near 1 on open water.

A lost track recovers after ``recover_frames`` consecutive good, mutually consistent boxes.
Prediction is constant velocity in pixels per frame from the last two good centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from usvdash.types import Box, TrackResult


@dataclass(frozen=True)
class LossParams:
    """Thresholds of the loss detector (per frame, so they do not depend on the frame rate's unit)."""

    min_score: float = 0.1
    """A frame is bad under this score: with ``make_tracker``'s calibrated scores, P(IoU > 0.5) < 0.1
    (chosen on the occlusion sets, docs/trackers.md); a raw score needs its own threshold."""
    bad_frames: int = 5
    max_outside_fraction: float = 0.5
    max_jump: float = 1.0
    """Largest centre step per frame, in units of the reference box's geometric-mean side."""
    max_scale_change: float = 1.6
    recover_frames: int = 3
    min_similarity: float = 0.0
    """0 switches the appearance test off."""
    appearance_lr: float = 0.02

    def __post_init__(self) -> None:
        checks = {
            "bad_frames": self.bad_frames >= 1,
            "recover_frames": self.recover_frames >= 1,
            "max_outside_fraction": 0.0 <= self.max_outside_fraction <= 1.0,
            "max_jump": self.max_jump > 0,
            "max_scale_change": self.max_scale_change > 1.0,
            "min_similarity": 0.0 <= self.min_similarity <= 1.0,
            "appearance_lr": 0.0 <= self.appearance_lr <= 1.0,
        }
        for name, good in checks.items():
            if not good:
                raise ValueError(f"LossParams.{name} out of range, got {getattr(self, name)!r}")


def outside_fraction(box: Box, frame_shape: tuple[int, ...]) -> float:
    """Fraction of the box area outside the image (1 for an empty box)."""
    if box.area <= 0:
        return 1.0
    height_px, width_px = frame_shape[:2]
    ix = max(0.0, min(box.x + box.w, width_px) - max(box.x, 0.0))
    iy = max(0.0, min(box.y + box.h, height_px) - max(box.y, 0.0))
    return min(max(1.0 - ix * iy / box.area, 0.0), 1.0)


def implausible_jump(box: Box, ref: Box, params: LossParams) -> bool:
    """True when ``box`` moved or rescaled too much in one frame against ``ref``."""
    side_ref = math.sqrt(max(ref.area, 1e-9))
    (cx, cy), (rx, ry) = box.center, ref.center
    if math.hypot(cx - rx, cy - ry) > params.max_jump * side_ref:
        return True
    ratio = math.sqrt(max(box.area, 1e-9)) / side_ref
    return not (1.0 / params.max_scale_change <= ratio <= params.max_scale_change)


class Appearance:
    """A hue-saturation histogram of the target, compared by Bhattacharyya distance."""

    BINS = (16, 16)

    def __init__(self, frame: np.ndarray, box: Box) -> None:
        self.reference = self.histogram(frame, box)

    @classmethod
    def histogram(cls, frame: np.ndarray, box: Box) -> np.ndarray | None:
        h_px, w_px = frame.shape[:2]
        x0, y0 = max(int(box.x), 0), max(int(box.y), 0)
        x1, y1 = min(int(box.x + box.w + 1), w_px), min(int(box.y + box.h + 1), h_px)
        if x1 - x0 < 2 or y1 - y0 < 2:
            return None
        patch = cv2.resize(frame[y0:y1, x0:x1], (32, 32), interpolation=cv2.INTER_AREA)
        hsv = cv2.cvtColor(patch, cv2.COLOR_BGR2HSV)
        hist = cv2.calcHist([hsv], [0, 1], None, list(cls.BINS), [0, 180, 0, 256])
        return cv2.normalize(hist, None, 1.0, 0.0, cv2.NORM_L1)

    def similarity(self, frame: np.ndarray, box: Box) -> float:
        """``1 - d_B`` in [0, 1]; 0 when the box has no pixels inside the frame."""
        hist = self.histogram(frame, box)
        if hist is None or self.reference is None:
            return 0.0
        return 1.0 - float(cv2.compareHist(self.reference, hist, cv2.HISTCMP_BHATTACHARYYA))

    def blend(self, frame: np.ndarray, box: Box, rate: float) -> None:
        hist = self.histogram(frame, box)
        if hist is not None and self.reference is not None and rate > 0:
            self.reference = (1.0 - rate) * self.reference + rate * hist


class LossDetector:
    """Feeds on every TrackResult and says whether the target is lost (and why)."""

    def __init__(self, params: LossParams | None = None) -> None:
        self.params = params or LossParams()
        self.reset(None)

    def reset(self, box: Box | None, frame: np.ndarray | None = None) -> None:
        """Start over from a known-good box (a new init); ``frame`` gives the target's appearance."""
        self.last_good_box: Box | None = box
        self.appearance = (  # off (min_similarity 0): no histograms
            Appearance(frame, box) if self.params.min_similarity > 0 and frame is not None and box is not None else None
        )
        self.similarity = 1.0
        self.lost = False
        self.reason: str | None = None
        self._prev: Box | None = box
        self._bad = 0
        self._good_streak = 0
        self._velocity_px = (0.0, 0.0)
        self._frames_since_good = 0

    def update(self, result: TrackResult, frame: np.ndarray) -> bool:
        """Account for one result on ``frame``; returns ``lost``."""
        p, box, frame_shape = self.params, result.box, frame.shape
        bad = box is None or not result.ok or (result.score >= 0 and result.score < p.min_score)
        if box is not None and self.appearance is not None and p.min_similarity > 0:
            self.similarity = self.appearance.similarity(frame, box)
            bad = bad or self.similarity < p.min_similarity
        hard: str | None = None
        if box is not None:
            ref = self._prev if self.lost else self.last_good_box
            if outside_fraction(box, frame_shape) > p.max_outside_fraction:
                hard = "box left the image"
            elif ref is not None and implausible_jump(box, ref, p):
                hard = "implausible jump in position or size"
        self._frames_since_good += 1
        if not self.lost:
            if hard:
                self._declare(hard)
            elif bad:
                self._bad += 1
                if self._bad >= p.bad_frames:
                    self._declare("low score, low similarity or tracker failure")
            else:
                self._accept(box, frame)
        elif not bad and not hard:
            self._good_streak += 1
            if self._good_streak >= p.recover_frames:
                self.lost, self.reason, self._velocity_px = False, None, (0.0, 0.0)
                self._accept(box, frame)
        else:
            self._good_streak = 0
        self._prev = box
        return self.lost

    def restart_from(self, box: Box) -> None:
        """The tracker was restarted on ``box`` while lost (another sensor says the target is there):
        the next box is compared with this one, and it must still prove itself for ``recover_frames``
        frames. The target's last good box and appearance are kept."""
        self._prev, self._good_streak = box, 0

    @property
    def doubtful(self) -> bool:
        """Not lost, but the last frame was bad (low score or similarity): the loss is pending."""
        return not self.lost and self._bad > 0

    @property
    def verdict(self) -> str:
        """``tracking``, ``doubtful`` (a bad frame, the loss is pending) or ``lost``: for the supervisor."""
        return "lost" if self.lost else ("doubtful" if self._bad > 0 else "tracking")

    @property
    def frames_since_good(self) -> int:
        """Frames since the last accepted box (0 on a good frame)."""
        return self._frames_since_good

    def predicted_box(self) -> Box | None:
        """Where the target should be now: the last good box moved at constant velocity."""
        b = self.last_good_box
        if b is None:
            return None
        n = self._frames_since_good
        return Box(b.x + self._velocity_px[0] * n, b.y + self._velocity_px[1] * n, b.w, b.h)

    def _declare(self, reason: str) -> None:
        self.lost, self.reason, self._good_streak = True, reason, 0

    def _accept(self, box: Box | None, frame: np.ndarray) -> None:
        assert box is not None
        if self.appearance is not None:
            self.appearance.blend(frame, box, self.params.appearance_lr)
        if self.last_good_box is not None and self._frames_since_good > 0:
            (cx, cy), (px, py) = box.center, self.last_good_box.center
            n = self._frames_since_good
            self._velocity_px = ((cx - px) / n, (cy - py) / n)
        self.last_good_box, self._bad, self._frames_since_good = box, 0, 0
