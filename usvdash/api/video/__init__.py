"""Per-viewer video: a shared ladder of encodings and a flow controller per viewer."""

from usvdash.api.video.flow import LEVELS, Level, ViewerFlow
from usvdash.api.video.ladder import VideoLadder

__all__ = ["LEVELS", "Level", "VideoLadder", "ViewerFlow"]
