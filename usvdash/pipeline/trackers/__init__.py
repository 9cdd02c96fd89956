"""Visual trackers behind one small interface.

    tracker = make_tracker("nanotrack")       # or mil, kcf, csrt, vittrack, nanotrack3, oracle, plug-ins
    tracker.init(frame, box)
    result = tracker.update(next_frame)       # TrackResult(box | None, score, ok)

``available()`` says which trackers are ready (model files present) and, if not, how to fix it.
"""

from usvdash.pipeline.trackers.base import Tracker
from usvdash.pipeline.trackers.registry import available, make_tracker

__all__ = ["Tracker", "available", "make_tracker"]
