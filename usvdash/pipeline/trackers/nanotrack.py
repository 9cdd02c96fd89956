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
SEA_BACKBONE = "nanotrack_sea_backbone.onnx"
SEA_HEAD = "nanotrack_sea_head.onnx"
"""NanoTrack v2 fine-tuned here on maritime pairs (``usvdash train nanotrack``; model card beside it)."""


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


@dataclass(frozen=True)
class NanoTrackSeaParams(NanoTrackParams):
    """As NanoTrackParams, but on onnxruntime by default: the pipeline the sea weights were
    fine-tuned and validated through (with cv2.TrackerNano's decode one held-out sequence fell
    by 27 AUC, docs/learning.md)."""

    engine: Literal["opencv", "onnxruntime"] = "onnxruntime"


def make_nanotrack(**params: Any) -> Any:
    """NanoTrack v2 (cv2.TrackerNano, or onnxruntime with engine='onnxruntime'); params: NanoTrackParams."""
    return _build(build_params(NanoTrackParams, params, "nanotrack"), (BACKBONE, HEAD), "nanotrack")


def make_nanotrack_sea(**params: Any) -> Any:
    """NanoTrack v2 with the weights fine-tuned for the sea, on onnxruntime; params: NanoTrackSeaParams."""
    return _build(build_params(NanoTrackSeaParams, params, "nanotrack-sea"), (SEA_BACKBONE, SEA_HEAD), "nanotrack-sea")


def _build(p: NanoTrackParams, files: tuple[str, str], name: str) -> Any:
    if p.engine == "onnxruntime":
        from usvdash.pipeline.trackers.nanotrack3 import NanoTrack3, NanoTrack3Params

        return NanoTrack3(NanoTrack3Params(score_size=16), files=files)
    cv_params = cv2.TrackerNano.Params()
    cv_params.backbone = str(model_path(files[0]))
    cv_params.neckhead = str(model_path(files[1]))
    cv_params.backend, cv_params.target = p.backend, p.target
    return OpenCvTracker(name, cv2.TrackerNano.create, cv_params, has_score=True)
