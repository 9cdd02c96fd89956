"""NanoTrack v2 through ``cv2.TrackerNano`` (backbone + neck/head ONNX pair).

Its score (the best softmax foreground probability) stays near 1 even when it drifts onto water,
so the shared loss detector also watches jumps and the frame border.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2

from usvdash.pipeline.trackers.base import build_params
from usvdash.pipeline.trackers.models import model_path
from usvdash.pipeline.trackers.opencv_classic import OpenCvTracker

BACKBONE = "nanotrack_v2_backbone.onnx"
HEAD = "nanotrack_v2_head.onnx"


@dataclass(frozen=True)
class NanoTrackParams:
    """cv2.TrackerNano settings; the model files come from the model cache."""

    backend: int = 0
    """cv2.dnn backend id (0: default)."""
    target: int = 0
    """cv2.dnn target id (0: CPU)."""


def make_nanotrack(**params: Any) -> OpenCvTracker:
    """NanoTrack v2 (cv2.TrackerNano); params: NanoTrackParams."""
    p = build_params(NanoTrackParams, params, "nanotrack")
    cv_params = cv2.TrackerNano_Params()
    cv_params.backbone = str(model_path(BACKBONE))
    cv_params.neckhead = str(model_path(HEAD))
    cv_params.backend, cv_params.target = p.backend, p.target
    return OpenCvTracker("nanotrack", cv2.TrackerNano.create, cv_params, has_score=True)
