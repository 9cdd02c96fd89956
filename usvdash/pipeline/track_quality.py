"""How far the operator should trust the tracker's box: ``none | tracking | doubtful | lost``.

A pure function of one tracker update, the previous box, the frame size and the loss detector's
verdict (``usvdash.pipeline.trackers.loss``), so the page can colour the box and raise the alarm
before the loss detector's ``bad_frames`` have passed:

- ``none``: no target picked;
- ``lost``: the loss detector says lost, or the tracker has no box or reports failure;
- ``doubtful``: the box is implausible or the confidence is low, any of
  - area over ``max_area_fraction`` of the frame, or a side over ``max_side_fraction`` of the frame's;
  - area changed by more than ``max_area_ratio`` (or under its inverse) since the previous box;
  - a calibrated score (``0 <= score <= 1``) under ``min_score``; trackers without one (OpenCV's MIL,
    KCF, CSRT give ``-1``) are judged on the box alone;
- ``tracking`` otherwise.
Published per video frame as ``track_quality`` and ``track_quality_reason`` (docs/api.md), as the worse
of this assessment and the perception verdict the supervisor gates on (``TrackQualityMonitor.judge``):
it can warn earlier than the supervisor acts, never report better than it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.types import Box, TrackResult, Verdict

TrackQualityState = Verdict


@dataclass(frozen=True)
class TrackQualityParams:
    """Thresholds of ``assess_track`` (fractions of the frame, ratios between consecutive frames)."""

    min_score: float = 0.35
    max_area_fraction: float = 0.25
    max_side_fraction: float = 0.8
    max_area_ratio: float = 1.8

    def __post_init__(self) -> None:
        checks = {
            "min_score": 0.0 <= self.min_score <= 1.0,
            "max_area_fraction": 0.0 < self.max_area_fraction <= 1.0,
            "max_side_fraction": 0.0 < self.max_side_fraction <= 1.0,
            "max_area_ratio": self.max_area_ratio > 1.0,
        }
        for name, good in checks.items():
            if not good:
                raise ValueError(f"TrackQualityParams.{name} out of range, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class TrackQuality:
    state: TrackQualityState
    reason: str | None
    """Why it is not ``tracking`` (None when it is, or when no target is picked)."""


def assess_track(
    track: TrackResult | None,
    prev_box: Box | None,
    frame_shape: tuple[int, ...],
    *,
    lost: bool,
    lost_reason: str | None = None,
    params: TrackQualityParams = TrackQualityParams(),
) -> TrackQuality:
    """The quality of one tracker update.

    Args:
        track: this frame's update, None when no target is picked.
        prev_box: the previous frame's box (None on the first frame after a pick).
        frame_shape: the image's shape, ``(height_px, width_px[, channels])``.
        lost: the loss detector's verdict; ``lost_reason`` its reason, if it gave one.
    Returns:
        The state and, unless ``tracking`` or ``none``, a reason in plain words.
    """
    if track is None:
        return TrackQuality("none", None)
    if lost:
        return TrackQuality("lost", lost_reason or "the loss detector declared the target lost")
    box = track.box
    if box is None or not track.ok or not box.is_finite() or box.w <= 0 or box.h <= 0:
        return TrackQuality("lost", "the tracker reports no box")
    height_px, width_px = int(frame_shape[0]), int(frame_shape[1])
    area_fraction = box.area / max(1.0, float(width_px * height_px))
    if area_fraction > params.max_area_fraction:
        return TrackQuality("doubtful", f"box covers {area_fraction * 100:.0f}% of the frame")
    side_fraction = max(box.w / max(1, width_px), box.h / max(1, height_px))
    if side_fraction > params.max_side_fraction:
        return TrackQuality("doubtful", f"box spans {side_fraction * 100:.0f}% of the frame")
    if prev_box is not None and prev_box.area > 0:
        ratio = box.area / prev_box.area
        if ratio > params.max_area_ratio or ratio < 1.0 / params.max_area_ratio:
            return TrackQuality("doubtful", f"box size jumped x{ratio:.2f} in one frame")
    score = track.score
    if math.isfinite(score) and 0.0 <= score <= 1.0 and score < params.min_score:
        return TrackQuality("doubtful", f"low confidence {score:.2f} (< {params.min_score:.2f})")
    return TrackQuality("tracking", None)


_RANK: dict[str, int] = {"none": 0, "tracking": 1, "doubtful": 2, "lost": 3}


def worse(a: TrackQuality, b: TrackQuality) -> TrackQuality:
    """The less trustworthy of two judgements (``a`` on a tie)."""
    return b if _RANK[b.state] > _RANK[a.state] else a


class TrackQualityMonitor:
    """Keeps the previous box between frames for ``assess_track`` (one per live loop)."""

    def __init__(self, params: TrackQualityParams | None = None) -> None:
        self.params = params or TrackQualityParams()
        self._prev_box: Box | None = None
        self.last = TrackQuality("none", None)

    def update(self, track: TrackResult | None, frame_shape: tuple[int, ...], *, lost: bool,
               lost_reason: str | None = None) -> TrackQuality:
        self.last = assess_track(track, self._prev_box, frame_shape, lost=lost, lost_reason=lost_reason,
                                 params=self.params)
        self._prev_box = track.box if track is not None else None
        return self.last

    def new_pick(self) -> None:
        """The operator picked another target: its first box is no jump from the last one's."""
        self._prev_box = None

    def judge(self, track: TrackResult | None, frame_shape: tuple[int, ...], verdict: str,
              reason: str | None) -> TrackQuality:
        """The worse of the perception ``verdict`` (with its ``reason``) and this frame's assessment."""
        if verdict == "none":
            return self.update(None, frame_shape, lost=False)
        own = self.update(track, frame_shape, lost=verdict == "lost", lost_reason=reason)
        given = TrackQuality(verdict, reason) if verdict in _RANK else TrackQuality("doubtful", reason)  # type: ignore[arg-type]
        self.last = worse(given, own)
        return self.last


__all__ = ["TrackQuality", "TrackQualityMonitor", "TrackQualityParams", "assess_track", "worse"]
