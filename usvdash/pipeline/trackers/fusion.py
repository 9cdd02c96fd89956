"""A fused tracker: two or more members, arbitrated per frame by calibrated confidence and agreement.

Each member is a registry tracker (so its ``score`` is calibrated to P(IoU > 0.5), see
``calibration.py``); member ``i`` is updated on every ``every[i]``-th frame (reduced rate keeps the
slow ones in the frame budget). Per frame, among the members updated on it:

- the winner is the member with the highest score; the fused box is the score-weighted mean of
  the boxes that agree with the winner's (``IoU >= agree_iou``; ``average=False``: the winner's box), and the
  fused score its score, raised to ``1 - prod_i (1 - s_i)`` over the members that agree with it
  (``IoU >= agree_iou``): independent agreeing members make a wrong box less likely;
- a member whose box has drifted from the winner's (``IoU < drift_iou``) while the winner is
  confident (``score >= reinit_score``) and more confident than it, on ``reinit_frames`` frames in
  a row, is re-initialised on the winner's box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from usvdash.pipeline.trackers.base import Tracker, build_params, check_box, check_frame, clip_box
from usvdash.types import Box, TrackResult


@dataclass(frozen=True)
class FusionParams:
    """Members (registry names), their update periods in frames, and the arbitration thresholds."""

    members: tuple[str, ...] = ("nanotrack3", "lightfc")
    every: tuple[int, ...] = ()
    """Update period of each member in frames (empty: every member on every frame)."""
    agree_iou: float = 0.5
    drift_iou: float = 0.3
    reinit_score: float = 0.7
    reinit_frames: int = 3
    average: bool = True
    """Agreeing members' boxes are averaged, weighted by score (else: the winner's box)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "members", tuple(self.members))
        object.__setattr__(self, "every", tuple(self.every) or (1,) * len(self.members))
        if len(self.members) < 2:
            raise ValueError(f"members must name at least 2 trackers, got {list(self.members)}")
        if "fusion" in self.members:
            raise ValueError("members cannot include 'fusion' itself")
        if len(self.every) != len(self.members) or min(self.every) < 1:
            raise ValueError(f"every must give one period >= 1 per member, got {list(self.every)}")
        if 1 not in self.every:
            raise ValueError(f"every: at least one member must run on every frame, got {list(self.every)}")
        for name in ("agree_iou", "drift_iou", "reinit_score"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.reinit_frames < 1:
            raise ValueError(f"reinit_frames must be >= 1, got {self.reinit_frames}")


class Fusion:
    """The fused tracker (module docstring); ``winner`` names the member chosen on the last frame."""

    def __init__(self, params: FusionParams, members: list[Tracker]) -> None:
        self.params = params
        self.members = members
        self.winner = params.members[0]
        self.reinits = [0] * len(members)
        """Re-initialisations per member so far."""
        self._drift = [0] * len(members)
        self._last: list[TrackResult | None] = [None] * len(members)
        self._frame = 0

    def init(self, frame: np.ndarray, box: Box) -> None:
        box = check_box(box, check_frame(frame).shape)
        for member in self.members:
            member.init(frame, box)
        self._last = [TrackResult(box, 1.0, True) for _ in self.members]
        self._drift = [0] * len(self.members)
        self._frame = 0

    def update(self, frame: np.ndarray) -> TrackResult:
        p = self.params
        self._frame += 1
        fresh = []
        for i, member in enumerate(self.members):
            if self._frame % p.every[i] == 0:
                self._last[i] = member.update(frame)
                fresh.append(i)
        scored = [i for i in fresh if (r := self._last[i]) is not None and r.box is not None]
        if not scored:
            return self._last[fresh[0]] or TrackResult(None, 0.0, False)
        win = max(scored, key=lambda i: self._result(i).score)
        best = self._result(win)
        assert best.box is not None
        self.winner = p.members[win]
        miss = 1.0 - max(best.score, 0.0)
        weights = [max(best.score, 1e-3)]
        boxes = [best.box.as_tuple()]
        for i in scored:
            other = self._result(i)
            if i == win or other.box is None:
                continue
            if other.box.iou(best.box) >= p.agree_iou:
                miss *= 1.0 - max(other.score, 0.0)
                weights.append(max(other.score, 1e-3))
                boxes.append(other.box.as_tuple())
                self._drift[i] = 0
            elif other.box.iou(best.box) < p.drift_iou and best.score >= p.reinit_score and best.score > other.score:
                self._drift[i] += 1
                restart = clip_box(best.box, frame.shape)
                if self._drift[i] >= p.reinit_frames and min(restart.w, restart.h) >= 4.0:
                    self.members[i].init(frame, restart)
                    self._last[i] = best
                    self._drift[i] = 0
                    self.reinits[i] += 1
            else:
                self._drift[i] = 0
        if p.average and len(boxes) > 1:
            x, y, w, h = (float(v) for v in np.average(np.array(boxes), axis=0, weights=weights))
            return TrackResult(Box(x, y, w, h), 1.0 - miss, best.ok)
        return TrackResult(best.box, 1.0 - miss, best.ok)

    def _result(self, i: int) -> TrackResult:
        result = self._last[i]
        assert result is not None
        return result


def make_fusion(**params: Any) -> Fusion:
    """Fusion of registry trackers (default nanotrack3 + lightfc, calibrated); params: FusionParams."""
    from usvdash.pipeline.trackers.registry import make_tracker

    p = build_params(FusionParams, params, "fusion")
    return Fusion(p, [make_tracker(name) for name in p.members])
