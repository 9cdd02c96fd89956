"""VitTrack through ``cv2.TrackerVit`` (OpenCV GSoC 2023 vision-transformer tracker).

Its score falls when the target is lost; ``ok`` is False below ``tracking_score_threshold``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2

from usvdash.pipeline.trackers.base import build_params
from usvdash.pipeline.trackers.models import model_path
from usvdash.pipeline.trackers.opencv_classic import OpenCvTracker

MODEL = "vittrack.onnx"


@dataclass(frozen=True)
class VitTrackParams:
    """cv2.TrackerVit settings."""

    tracking_score_threshold: float = 0.2
    """Below this score update() reports ok=False (the box is still the best guess)."""
    backend: int = 0
    target: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.tracking_score_threshold <= 1.0:
            raise ValueError(
                f"tracking_score_threshold must be in [0, 1], got {self.tracking_score_threshold}"
            )


def make_vittrack(**params: Any) -> OpenCvTracker:
    """VitTrack (cv2.TrackerVit); params: VitTrackParams."""
    p = build_params(VitTrackParams, params, "vittrack")
    cv_params = cv2.TrackerVit.Params()
    cv_params.net = str(model_path(MODEL))
    cv_params.tracking_score_threshold = p.tracking_score_threshold
    cv_params.backend, cv_params.target = p.backend, p.target
    return OpenCvTracker("vittrack", cv2.TrackerVit.create, cv_params, has_score=True)
