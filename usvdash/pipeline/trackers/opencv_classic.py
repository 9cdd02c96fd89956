"""OpenCV's classic trackers (contrib wheel): MIL, KCF and CSRT.

None of them has a confidence (``getTrackingScore()`` is -1), so their score is ``NO_SCORE`` and the
shared loss detector relies on ``ok``, the box leaving the frame, and implausible jumps.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Any

import cv2
import numpy as np

from usvdash.pipeline.trackers.base import NO_SCORE, build_params, check_box, check_frame, int_rect
from usvdash.types import Box, TrackResult


@dataclass(frozen=True)
class MilParams:
    """cv2.TrackerMIL_Params (OpenCV's defaults)."""

    sampler_init_in_radius: float = 3.0
    sampler_init_max_neg_num: int = 65
    sampler_search_win_size: float = 25.0
    sampler_track_in_radius: float = 4.0
    sampler_track_max_pos_num: int = 100000
    sampler_track_max_neg_num: int = 65
    feature_set_num_features: int = 250


@dataclass(frozen=True)
class KcfParams:
    """cv2.TrackerKCF_Params (OpenCV's defaults)."""

    detect_thresh: float = 0.5
    sigma: float = 0.2
    lambda_: float = 0.0001
    interp_factor: float = 0.075
    output_sigma_factor: float = 1.0 / 16.0
    resize: bool = True
    max_patch_size: int = 80 * 80
    compress_feature: bool = True
    compressed_size: int = 2


@dataclass(frozen=True)
class CsrtParams:
    """cv2.TrackerCSRT_Params (OpenCV's defaults)."""

    use_hog: bool = True
    use_color_names: bool = True
    use_gray: bool = True
    use_rgb: bool = False
    use_segmentation: bool = True
    padding: float = 3.0
    template_size: float = 200.0
    number_of_scales: int = 33
    scale_step: float = 1.02
    filter_lr: float = 0.02
    psr_threshold: float = 0.035


_CV_NAMES = {  # our snake_case field -> OpenCV's attribute
    "sampler_init_in_radius": "samplerInitInRadius",
    "sampler_init_max_neg_num": "samplerInitMaxNegNum",
    "sampler_search_win_size": "samplerSearchWinSize",
    "sampler_track_in_radius": "samplerTrackInRadius",
    "sampler_track_max_pos_num": "samplerTrackMaxPosNum",
    "sampler_track_max_neg_num": "samplerTrackMaxNegNum",
    "feature_set_num_features": "featureSetNumFeatures",
}


_LOG_LOCK = threading.Lock()


@contextmanager
def quiet_opencv() -> Iterator[None]:
    """OpenCV's warnings off while creating a tracker, then the caller's log level back.

    OpenCV 5's dnn prints "setPreferableTarget Targets are not supported by the new graph engine" at
    every ``cv2.TrackerNano``/``TrackerVit`` creation (each pick), although the CPU target it is given
    is what runs. Only the default level (warnings) is lowered, for the creation only; a caller who
    asked for more (info, debug) keeps seeing everything. The lock keeps two creations from restoring
    each other's level."""
    with _LOG_LOCK:
        level = cv2.utils.logging.getLogLevel()
        if level == cv2.utils.logging.LOG_LEVEL_WARNING:
            cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        try:
            yield
        finally:
            cv2.utils.logging.setLogLevel(level)


class OpenCvTracker:
    """Wraps one ``cv2.Tracker``; a new OpenCV object is created at every ``init``.

    Used by the classic family here and by the OpenCV deep trackers (nanotrack, vittrack).
    """

    def __init__(self, name: str, create: Any, cv_params: Any, *, has_score: bool = False) -> None:
        self.name = name
        self._create, self._cv_params = create, cv_params
        self._has_score = has_score
        self._tracker: Any = None
        self._shape: tuple[int, ...] | None = None

    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = check_frame(frame)
        box = check_box(box, frame.shape)
        with quiet_opencv():
            self._tracker = self._create(self._cv_params)
        self._tracker.init(frame, int_rect(box))
        self._shape = frame.shape

    def update(self, frame: np.ndarray) -> TrackResult:
        if self._tracker is None:
            raise RuntimeError(f"tracker '{self.name}': call init(frame, box) before update(frame)")
        frame = check_frame(frame)
        if frame.shape != self._shape:
            raise ValueError(f"frame shape {frame.shape} differs from the init frame's {self._shape}")
        ok, rect = self._tracker.update(frame)
        score = float(self._tracker.getTrackingScore()) if self._has_score else NO_SCORE
        x, y, w, h = (float(v) for v in rect)
        # Scored (deep) trackers still give their best guess when they report failure; the
        # classic ones leave garbage there.
        if (not ok and not self._has_score) or w <= 0 or h <= 0:
            return TrackResult(None, score, bool(ok))
        return TrackResult(Box(x, y, w, h), score, bool(ok))


def _cv_params(cv_cls: Any, params: Any) -> Any:
    cv_params = cv_cls()
    for field, value in asdict(params).items():
        setattr(cv_params, _CV_NAMES.get(field, field), value)
    return cv_params


def make_mil(**params: Any) -> OpenCvTracker:
    """OpenCV MIL (multiple-instance learning); params: MilParams."""
    p = build_params(MilParams, params, "mil")
    return OpenCvTracker("mil", cv2.TrackerMIL.create, _cv_params(cv2.TrackerMIL.Params, p))


def make_kcf(**params: Any) -> OpenCvTracker:
    """OpenCV KCF (kernelised correlation filter); params: KcfParams."""
    p = build_params(KcfParams, params, "kcf")
    return OpenCvTracker("kcf", cv2.TrackerKCF.create, _cv_params(cv2.TrackerKCF.Params, p))


def make_csrt(**params: Any) -> OpenCvTracker:
    """OpenCV CSRT (channel and spatial reliability DCF); params: CsrtParams."""
    p = build_params(CsrtParams, params, "csrt")
    return OpenCvTracker("csrt", cv2.TrackerCSRT.create, _cv_params(cv2.TrackerCSRT.Params, p))
