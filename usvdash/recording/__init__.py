"""Recording and replay: every run kept as MCAP (Foxglove's schemas), read back as sources.

- ``Recorder`` (``recorder.py``): the live loop's recording sink, on its own thread.
- ``open_recording``/``Recording`` (``reader.py``): read a file back, also one cut short by a kill.
- ``RecordingFrames``, ``RecordingNav``, ``ReplayBackend`` (``replay.py``): a recording as the
  loop's world (open loop: the thrust goes nowhere).
"""

from usvdash.recording.recorder import PeriodItem, Recorder, RecorderStats
from usvdash.recording.records import FrameRecord

__all__ = ["FrameRecord", "PeriodItem", "Recorder", "RecorderStats"]
