"""Frame sources: the simulator's camera, video files, image folders, live cameras and RTSP."""

from usvdash.pipeline.sources.base import FrameSource
from usvdash.pipeline.sources.registry import make_source, source_names

__all__ = ["FrameSource", "make_source", "source_names"]
