"""Recording and replay: every run kept as MCAP (Foxglove's schemas), read back as sources.

- ``Recorder`` (``recorder.py``): the live loop's recording sink, on its own thread.
- ``open_recording``/``Recording`` (``reader.py``): read a file back, also one cut short by a kill.
- ``RecordingFrames``, ``RecordingNav``, ``ReplayBackend`` (``replay.py``): a recording as the
  loop's world (open loop: the thrust goes nowhere).
- ``export_ros2`` (``ros2.py``): a recording as a ROS 2 bag (rosbag2 folder, CDR; the ``ros2`` extra).

Names are imported lazily (PEP 562): ``usvdash export --help`` loads neither the recorder nor MCAP.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from usvdash.recording.recorder import PeriodItem, Recorder, RecorderStats
    from usvdash.recording.records import FrameRecord

_EXPORTS = {
    "FrameRecord": "usvdash.recording.records",
    "PeriodItem": "usvdash.recording.recorder",
    "Recorder": "usvdash.recording.recorder",
    "RecorderStats": "usvdash.recording.recorder",
}
__all__ = ["FrameRecord", "PeriodItem", "Recorder", "RecorderStats"]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'usvdash.recording' has no attribute '{name}'")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
