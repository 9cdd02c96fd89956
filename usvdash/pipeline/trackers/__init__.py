"""Visual trackers behind one small interface.

    tracker = make_tracker("nanotrack")       # or mil, kcf, csrt, vittrack, nanotrack3, oracle, plug-ins
    tracker.init(frame, box)
    result = tracker.update(next_frame)       # TrackResult(box | None, score, ok)

``available()`` says which trackers are ready (model files present) and, if not, how to fix it.
Names are imported lazily (PEP 562), so importing a submodule (the registry's names, for a CLI
check) loads neither OpenCV nor the calibration tables.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from usvdash.pipeline.trackers.base import Tracker
    from usvdash.pipeline.trackers.registry import available, make_tracker

_EXPORTS = {
    "Tracker": "usvdash.pipeline.trackers.base",
    "available": "usvdash.pipeline.trackers.registry",
    "make_tracker": "usvdash.pipeline.trackers.registry",
}
__all__ = ["Tracker", "available", "make_tracker"]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'usvdash.pipeline.trackers' has no attribute '{name}'")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
