"""Wrap a pytracking tracker (ATOM, DiMP, ToMP, TaMOs) or SeqTrack as a usvdash tracker.

Both code bases drive a tracker the same way, on RGB images with ``[x, y, w, h]`` boxes::

    out = tracker.initialize(image_rgb, {"init_bbox": [x, y, w, h]})
    out = tracker.track(image_rgb)            # {"target_bbox": [x, y, w, h], ...}

so one adapter, ``PytrackingAdapter``, turns any of them into usvdash's ``init(frame, box)`` /
``update(frame) -> TrackResult``. ``make_tracker`` (the entry point) builds the real tracker when
its code is installed (``backend="pytracking"`` or ``"seqtrack"``) and otherwise a stand-in with the
same interface (``StandInTracker``, OpenCV's KCF), so the plug-in runs, and is tested, anywhere.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np

from usvdash.pipeline.trackers.base import NO_SCORE, build_params, check_box, check_frame, int_rect
from usvdash.types import Box, TrackResult


@dataclass(frozen=True)
class PytrackingParams:
    """Which tracker to build."""

    backend: Literal["auto", "pytracking", "seqtrack", "stand-in"] = "auto"
    """auto: pytracking if importable, else the stand-in."""
    tracker_name: str = "dimp"
    """pytracking: atom, dimp, tomp, tamos; SeqTrack: seqtrack."""
    param_name: str = "dimp50"
    """pytracking parameter file (dimp18, dimp50, prdimp50, tomp50, ...) or SeqTrack yaml name."""
    dataset_name: str = "lasot"
    """SeqTrack only: the test-time dataset its settings are tuned for."""


class StandInTracker:
    """A pytracking-style tracker (initialize/track on RGB) built on cv2.TrackerKCF."""

    def initialize(self, image: np.ndarray, info: dict[str, Any]) -> dict[str, Any]:
        self._kcf = cv2.TrackerKCF.create()
        x, y, w, h = info["init_bbox"]
        self._kcf.init(image, int_rect(Box(x, y, w, h)))
        return {}

    def track(self, image: np.ndarray, info: dict[str, Any] | None = None) -> dict[str, Any]:
        ok, rect = self._kcf.update(image)
        return {"target_bbox": [float(v) for v in rect] if ok else None}


class PytrackingAdapter:
    """usvdash Tracker around an object with pytracking's ``initialize`` / ``track``."""

    def __init__(self, impl: Any) -> None:
        self.impl = impl

    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = check_frame(frame)
        box = check_box(box, frame.shape)
        # pytracking and SeqTrack read images as RGB.
        self.impl.initialize(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB), {"init_bbox": list(box.as_tuple())})

    def update(self, frame: np.ndarray) -> TrackResult:
        frame = check_frame(frame)
        out = self.impl.track(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        bbox = out.get("target_bbox")
        # ToMP/TaMOs report 'object_presence_score'; DiMP keeps its max score in debug_info.
        score = out.get("object_presence_score", getattr(self.impl, "debug_info", {}).get("max_score", NO_SCORE))
        if bbox is None or bbox[2] <= 0 or bbox[3] <= 0:
            return TrackResult(None, float(score), False)
        return TrackResult(Box(*(float(v) for v in bbox)), float(score), True)


def _build_pytracking(p: PytrackingParams) -> Any:
    # Needs pytracking on sys.path, its networks downloaded and pytracking/evaluation/local.py
    # pointing at them (network_path); torch with CUDA is strongly advised (CPU works, slowly).
    from pytracking.evaluation import Tracker  # type: ignore[import-not-found]

    spec = Tracker(p.tracker_name, p.param_name)
    params = spec.get_parameters()
    params.debug, params.visualization = 0, False
    return spec.create_tracker(params)


def _build_seqtrack(p: PytrackingParams) -> Any:
    # Needs the SeqTrack repository on sys.path (its `lib` package) and its checkpoints in the
    # folder lib/test/evaluation/local.py names.
    from lib.test.evaluation.tracker import Tracker  # type: ignore[import-not-found]

    spec = Tracker(p.tracker_name, p.param_name, p.dataset_name)
    return spec.create_tracker(spec.get_parameters())


def make_tracker(**params: Any) -> PytrackingAdapter:
    """A pytracking / SeqTrack tracker for usvdash (stand-in KCF when neither is installed)."""
    p = build_params(PytrackingParams, params, "pytracking_example")
    backend = p.backend
    if backend == "auto":
        backend = "pytracking" if importlib.util.find_spec("pytracking") else "stand-in"
    if backend == "pytracking":
        return PytrackingAdapter(_build_pytracking(p))
    if backend == "seqtrack":
        return PytrackingAdapter(_build_seqtrack(p))
    return PytrackingAdapter(StandInTracker())
