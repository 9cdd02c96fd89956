"""A video file as a frame source (cv2.VideoCapture), frame by frame, time from the container.

Not live: ``read()`` decodes the next frame, so nothing is dropped (benchmarks and replays want
every frame). For a file played *as if* it were a camera, use the "camera" source with the path.
"""

from __future__ import annotations

from pathlib import Path

import cv2

from usvdash.errors import ConfigError
from usvdash.pipeline.sources.base import SourceBase, check_hfov, intrinsics_for
from usvdash.types import CameraFrame, CameraIntrinsics


class VideoFileSource(SourceBase):
    """Frames of a video file; ``t_s = frame_index / fps`` (the container's frame rate).

    Args:
        path: the video file (anything FFmpeg reads: MP4, AVI, MKV ...).
        hfov_deg: horizontal field of view used when no ``intrinsics`` are given.
        intrinsics: a calibration for the video's resolution.
        loop: start again at the end instead of ending (for demos).
        fps: override the container's frame rate (some files report 0 or nonsense).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        hfov_deg: float = 60.0,
        intrinsics: CameraIntrinsics | None = None,
        loop: bool = False,
        fps: float | None = None,
    ) -> None:
        super().__init__()
        self.path = Path(path)
        if not self.path.is_file():
            raise ConfigError(f"source video path '{self.path}' is not a file")
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise ConfigError(f"source video '{self.path}' cannot be opened by OpenCV/FFmpeg")
        container_fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if fps is not None and not fps > 0:
            raise ConfigError(f"source video fps must be > 0, got {fps!r}")
        self.fps = float(fps) if fps is not None else (container_fps if container_fps > 0 else 30.0)
        self.frame_count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        width = int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self.intrinsics = intrinsics_for(width, height, check_hfov(hfov_deg), intrinsics)
        self.loop = loop
        self._index = 0  # frames returned so far (across loops: time keeps increasing)

    def read(self) -> CameraFrame | None:
        if self.ended:
            return None
        ok, image = self._cap.read()
        if not ok and self.loop and self._index > 0:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, image = self._cap.read()
        if not ok or image is None:
            self._ended = True
            return None
        frame = CameraFrame(image=image, t_s=self._index / self.fps, intrinsics=self.intrinsics)
        self._index += 1
        return frame

    def close(self) -> None:
        super().close()
        self._cap.release()
