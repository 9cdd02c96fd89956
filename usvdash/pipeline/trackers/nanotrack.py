"""NanoTrack v2 through ``cv2.TrackerNano`` (backbone + neck/head ONNX pair).

Its score (the best softmax foreground probability) stays near 1 even when it drifts onto water,
so the shared loss detector also watches jumps and the frame border.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import cv2

from usvdash.pipeline.trackers.base import build_params
from usvdash.pipeline.trackers.models import model_path
from usvdash.pipeline.trackers.opencv_classic import OpenCvTracker

BACKBONE = "nanotrack_v2_backbone.onnx"
HEAD = "nanotrack_v2_head.onnx"


@dataclass(frozen=True)
class NanoTrackParams:
    """cv2.TrackerNano settings; the model files come from the model cache."""

    engine: Literal["opencv", "onnxruntime"] = "opencv"
    """opencv: cv2.TrackerNano. onnxruntime: the same v2 pair through usvdash's own Siamese
    pipeline (nanotrack3.py, score_size 16): faster here, with its re-acquisition and a score that
    drops on loss."""
    backend: int = 0
    """cv2.dnn backend id (0: default); engine opencv only."""
    target: int = 0
    """cv2.dnn target id (0: CPU); engine opencv only."""

    def __post_init__(self) -> None:
        if self.engine not in ("opencv", "onnxruntime"):
            raise ValueError(f"engine must be 'opencv' or 'onnxruntime', got {self.engine!r}")


def make_nanotrack(**params: Any) -> Any:
    """NanoTrack v2 (cv2.TrackerNano, or onnxruntime with engine='onnxruntime'); params: NanoTrackParams."""
    p = build_params(NanoTrackParams, params, "nanotrack")
    if p.engine == "onnxruntime":
        from usvdash.pipeline.trackers.nanotrack3 import NanoTrack3, NanoTrack3Params

        return NanoTrack3(NanoTrack3Params(score_size=16), files=(BACKBONE, HEAD))
    cv_params = cv2.TrackerNano.Params()
    cv_params.backbone = str(model_path(BACKBONE))
    cv_params.neckhead = str(model_path(HEAD))
    cv_params.backend, cv_params.target = p.backend, p.target
    return OpenCvTracker("nanotrack", cv2.TrackerNano.create, cv_params, has_score=True)
