"""Verified re-acquisition: a re-detected candidate moves the track only after it has been checked.

While the loss detector says "lost", the tracker keeps its normal (windowed) search and reports
that result, exactly as with re-acquisition off; a wider search proposes a candidate box each
frame, and the track jumps to it only when the candidate passes every test, on ``confirm_frames``
consecutive frames:

1. confidence: ``score_c >= min_score`` and ``score_c >= score_t + min_margin`` (``score_t``: the
   normal search's confidence on the same frame);
2. it is elsewhere: ``IoU(candidate, track) < max_overlap`` (else the normal track already has it);
3. motion gate: ``||c_c - c_pred|| <= side * min(gate + gate_growth * n_lost, gate_max)``, with
   ``c_pred`` the loss detector's constant-velocity prediction, ``side`` the geometric-mean side of
   the last good box and ``n_lost`` the frames since it;
4. appearance: ``max(ncc(P_c, P_first), ncc(P_c, P_last)) >= min_appearance``, the zero-mean
   normalised cross-correlation of 32 x 32 grey patches of the candidate and of the first and the
   last confirmed boxes;
5. agreement: consecutive candidates move by at most ``max_step`` sides per frame between checks.

A false "lost" therefore costs nothing: the normal search keeps tracking, and a candidate on the
target overlaps the track (test 2) and is ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from usvdash.types import Box

PATCH_PX = 32


@dataclass(frozen=True)
class ReacquireParams:
    """The tests a re-acquisition candidate passes before the track moves (module docstring)."""

    min_score: float = 0.6
    min_margin: float = 0.2
    max_overlap: float = 0.5
    gate: float = 1.0
    gate_growth: float = 0.02
    gate_max: float = 3.0
    min_appearance: float = 0.3
    confirm_frames: int = 3
    max_step: float = 0.5

    def __post_init__(self) -> None:
        for name in ("min_score", "max_overlap", "min_appearance"):
            if not -1.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"ReacquireParams.{name} must be in [-1, 1], got {getattr(self, name)!r}")
        for name in ("min_margin", "gate", "gate_growth", "gate_max", "max_step"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"ReacquireParams.{name} must be a finite number >= 0, got {getattr(self, name)!r}")
        if self.confirm_frames < 1:
            raise ValueError(f"ReacquireParams.confirm_frames must be >= 1, got {self.confirm_frames}")


def grey_patch(frame: np.ndarray, box: Box) -> np.ndarray | None:
    """The box's pixels as a zero-mean, unit-norm 32 x 32 grey patch (None when off the frame)."""
    h_px, w_px = frame.shape[:2]
    x0, y0 = max(int(box.x), 0), max(int(box.y), 0)
    x1, y1 = min(int(math.ceil(box.x + box.w)), w_px), min(int(math.ceil(box.y + box.h)), h_px)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    grey = cv2.cvtColor(frame[y0:y1, x0:x1], cv2.COLOR_BGR2GRAY)
    patch = cv2.resize(grey, (PATCH_PX, PATCH_PX), interpolation=cv2.INTER_AREA).astype(np.float32)
    patch -= patch.mean()
    norm = float(np.linalg.norm(patch))
    return patch / norm if norm > 1e-6 else None


class Reacquirer:
    """Holds the templates and the pending candidate; says when a candidate is verified."""

    def __init__(self, params: ReacquireParams) -> None:
        self.params = params
        self._first: np.ndarray | None = None
        self._last: np.ndarray | None = None
        self._pending: list[Box] = []
        self.last_reason = ""
        """Why the last candidate was refused (for tests and the page)."""

    def reset(self, frame: np.ndarray, box: Box) -> None:
        self._first = self._last = grey_patch(frame, box)
        self._pending = []

    def confirm(self, frame: np.ndarray, box: Box) -> None:
        """A box the loss detector accepted: the new last template; pending candidates are dropped."""
        patch = grey_patch(frame, box)
        if patch is not None:
            self._last = patch
        self._pending = []

    def appearance(self, frame: np.ndarray, box: Box) -> float:
        patch = grey_patch(frame, box)
        refs = [r for r in (self._first, self._last) if r is not None]
        if patch is None or not refs:
            return -1.0
        return max(float(np.sum(patch * r)) for r in refs)

    def verify(
        self, frame: np.ndarray, candidate: Box, score_c: float, track: Box, score_t: float,
        predicted: Box, frames_lost: int, *, gap_frames: int = 1,
    ) -> bool:
        """Account for this frame's candidate; True when it has passed ``confirm_frames`` checks in a row.

        ``gap_frames``: frames since the previous check (the agreement step scales with it).
        """
        p = self.params
        side = math.sqrt(max(predicted.area, 1e-9))
        (cx, cy), (px, py) = candidate.center, predicted.center
        gate = side * min(p.gate + p.gate_growth * frames_lost, p.gate_max)
        reason = ""
        if score_c < p.min_score or score_c < score_t + p.min_margin:
            reason = "not confident enough"
        elif candidate.iou(track) >= p.max_overlap:
            reason = "the normal track already covers it"
        elif math.hypot(cx - px, cy - py) > gate:
            reason = "outside the motion gate"
        elif self.appearance(frame, candidate) < p.min_appearance:
            reason = "does not look like the target"
        elif self._pending:
            (qx, qy) = self._pending[-1].center
            if math.hypot(cx - qx, cy - qy) > p.max_step * side * gap_frames:
                self._pending = []  # a new candidate starts its own count
        self.last_reason = reason
        if reason:
            self._pending = []
            return False
        self._pending.append(candidate)
        if len(self._pending) >= p.confirm_frames:
            self._pending = []
            return True
        return False
