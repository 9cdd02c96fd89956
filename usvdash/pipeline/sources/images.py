"""A folder of images (an OTB/GOT-10k sequence) as a frame source, in name order, at a set fps."""

from __future__ import annotations

from pathlib import Path

import cv2

from usvdash.errors import ConfigError
from usvdash.pipeline.sources.base import SourceBase, check_hfov, intrinsics_for
from usvdash.types import CameraFrame, CameraIntrinsics

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


class ImageFolderSource(SourceBase):
    """Every image in ``path`` sorted by name; ``t_s = index / fps``.

    Args:
        path: the folder (e.g. ``.../sequences/Crossing/img``).
        fps: the rate the sequence was recorded at (sets the time stamps), > 0.
        hfov_deg: horizontal field of view used when no ``intrinsics`` are given.
        intrinsics: a calibration for the images' resolution.
    """

    def __init__(
        self,
        path: str | Path,
        fps: float = 30.0,
        *,
        hfov_deg: float = 60.0,
        intrinsics: CameraIntrinsics | None = None,
    ) -> None:
        super().__init__()
        self.path = Path(path)
        if not self.path.is_dir():
            raise ConfigError(f"source images path '{self.path}' is not a folder")
        if not (isinstance(fps, int | float) and fps > 0):
            raise ConfigError(f"source images fps must be > 0, got {fps!r}")
        self.fps = float(fps)
        self.files = sorted(
            p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()
        )
        if not self.files:
            raise ConfigError(
                f"source images folder '{self.path}' has no images ({', '.join(IMAGE_SUFFIXES)})"
            )
        self._hfov_deg = check_hfov(hfov_deg)
        self._given = intrinsics
        self.intrinsics: CameraIntrinsics | None = None
        self._index = 0

    def __len__(self) -> int:
        return len(self.files)

    def read(self) -> CameraFrame | None:
        if self.ended or self._index >= len(self.files):
            self._ended = True
            return None
        file = self.files[self._index]
        image = cv2.imread(str(file), cv2.IMREAD_COLOR)
        if image is None:
            raise ConfigError(f"source images: '{file}' is not a readable image")
        height, width = image.shape[:2]
        if self.intrinsics is None or (self.intrinsics.width_px, self.intrinsics.height_px) != (
            width,
            height,
        ):
            self.intrinsics = intrinsics_for(width, height, self._hfov_deg, self._given)
        frame = CameraFrame(image=image, t_s=self._index / self.fps, intrinsics=self.intrinsics)
        self._index += 1
        return frame
