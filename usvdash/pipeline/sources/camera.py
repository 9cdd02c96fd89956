"""A live camera (device index, RTSP/HTTP URL, or a file played as a camera) via cv2.VideoCapture.

Why a grabber thread: OpenCV and the camera driver buffer frames; a tracker slower than the
camera would then work on ever older images and the boat would steer on the past. A thread
reads continuously and keeps only the newest frame, so ``read()`` never waits and a slow
consumer skips frames (counted in ``frames_dropped``) instead of falling behind. A live stream
that fails (cable, Wi-Fi, RTSP server restart) is reopened every ``reconnect_s``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from usvdash.errors import ConfigError
from usvdash.pipeline.sources.base import SourceBase, check_hfov, intrinsics_for
from usvdash.types import CameraFrame, CameraIntrinsics

log = logging.getLogger(__name__)

URL_SCHEMES = ("rtsp://", "rtsps://", "rtmp://", "http://", "https://", "udp://", "tcp://")


class CameraSource(SourceBase):
    """The newest frame of a live camera; ``t_s`` is seconds since the source opened (monotonic).

    Args:
        device: a V4L2 device index (0 = /dev/video0), an RTSP/HTTP URL, or a video file path
            (played in real time at its own fps, like a camera; for tests and demos).
        hfov_deg: horizontal field of view used when no ``intrinsics`` are given.
        intrinsics: a calibration for the stream's resolution.
        width_px, height_px, fps: requested capture mode (devices only; the driver may refuse).
        realtime: pace a file at its fps (default True for files; live streams pace themselves).
        reconnect_s: wait between reopen attempts of a failed live stream.
    """

    def __init__(
        self,
        device: int | str = 0,
        *,
        hfov_deg: float = 60.0,
        intrinsics: CameraIntrinsics | None = None,
        width_px: int | None = None,
        height_px: int | None = None,
        fps: float | None = None,
        realtime: bool | None = None,
        reconnect_s: float = 1.0,
    ) -> None:
        super().__init__()
        self._hfov_deg = check_hfov(hfov_deg)
        self._given = intrinsics
        self.device, self.is_file = _parse_device(device)
        if reconnect_s <= 0:
            raise ConfigError(f"source camera reconnect_s must be > 0, got {reconnect_s!r}")
        self._reconnect_s = float(reconnect_s)
        self._mode = (width_px, height_px, fps)
        self._cap = self._open()
        self._realtime = self.is_file if realtime is None else bool(realtime)
        file_fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self._pace_fps = (fps or file_fps or 30.0) if self._realtime else None
        self.intrinsics: CameraIntrinsics | None = None
        self._cond = threading.Condition()
        self._latest: tuple[np.ndarray, float] | None = None
        self._seq = 0  # frames grabbed
        self._returned_seq = 0  # seq of the last frame read() returned
        self.frames_dropped = 0
        self.reconnects = 0
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._grab_loop, name="camera-grabber", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ FrameSource
    def read(self) -> CameraFrame | None:
        """The newest frame if one arrived since the last call, else None (never waits)."""
        with self._cond:
            return self._take()

    def wait(self, timeout_s: float) -> CameraFrame | None:
        """Like ``read`` but waits up to ``timeout_s`` for a new frame."""
        with self._cond:
            self._cond.wait_for(lambda: self._seq > self._returned_seq or self.ended, timeout_s)
            return self._take()

    def __iter__(self) -> Iterator[CameraFrame]:
        while not self.ended:
            frame = self.wait(0.1)
            if frame is not None:
                yield frame
        if (frame := self.read()) is not None:  # a last frame grabbed just before the end
            yield frame

    def close(self) -> None:
        super().close()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not threading.current_thread():
            self._thread.join(2.0)

    @property
    def frames_grabbed(self) -> int:
        with self._cond:
            return self._seq

    # ------------------------------------------------------------------ internals
    def _take(self) -> CameraFrame | None:
        if self._latest is None or self._seq == self._returned_seq:
            return None
        self.frames_dropped += self._seq - self._returned_seq - 1
        self._returned_seq = self._seq
        image, t_s = self._latest
        height, width = image.shape[:2]
        if self.intrinsics is None or (self.intrinsics.width_px, self.intrinsics.height_px) != (
            width,
            height,
        ):
            self.intrinsics = intrinsics_for(width, height, self._hfov_deg, self._given)
        return CameraFrame(image=image, t_s=t_s, intrinsics=self.intrinsics)

    def _open(self) -> cv2.VideoCapture:
        if isinstance(self.device, str) and self.device.lower().startswith(URL_SCHEMES):
            cap = cv2.VideoCapture(self.device, cv2.CAP_FFMPEG)
        else:
            cap = cv2.VideoCapture(self.device)
        if not cap.isOpened():
            cap.release()
            raise ConfigError(
                f"source camera device {self.device!r} cannot be opened"
                " (check the index with `v4l2-ctl --list-devices`, or the URL with ffprobe)"
            )
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # honoured by V4L2; others ignore it
        width_px, height_px, fps = self._mode
        if not self.is_file:
            if width_px:
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, width_px)
            if height_px:
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height_px)
            if fps:
                cap.set(cv2.CAP_PROP_FPS, fps)
        return cap

    def _grab_loop(self) -> None:
        cap = self._cap
        next_s = time.monotonic()
        try:
            while not self.closed:
                ok, image = cap.read()
                if not ok or image is None:
                    if self.is_file:
                        break
                    reopened = self._reconnect(cap)
                    if reopened is None:
                        break
                    cap = reopened
                    continue
                now = time.monotonic()
                with self._cond:
                    self._latest = (image, now - self._t0)
                    self._seq += 1
                    self._cond.notify_all()
                if self._pace_fps:
                    next_s += 1.0 / self._pace_fps
                    self._closed.wait(max(0.0, next_s - time.monotonic()))
        finally:
            if cap is not None:
                cap.release()
            with self._cond:
                self._ended = True
                self._cond.notify_all()

    def _reconnect(self, cap: cv2.VideoCapture) -> cv2.VideoCapture | None:
        cap.release()
        while not self._closed.wait(self._reconnect_s):
            try:
                new = self._open()
            except ConfigError as exc:
                log.warning(
                    "camera %r lost; retry in %.1f s: %s", self.device, self._reconnect_s, exc
                )
                continue
            self.reconnects += 1
            log.warning("camera %r reconnected", self.device)
            return new
        return None


def _parse_device(device: int | str) -> tuple[int | str, bool]:
    """(what VideoCapture gets, whether it is a file)."""
    if isinstance(device, bool):
        raise ConfigError(f"source camera device must be an index, URL or file, got {device!r}")
    if isinstance(device, int):
        if device < 0:
            raise ConfigError(f"source camera device index must be >= 0, got {device}")
        return device, False
    text = str(device).strip()
    if text.isdigit():
        return int(text), False
    if text.lower().startswith(URL_SCHEMES):
        return text, False
    if Path(text).is_file():
        return text, True
    if text.startswith("/dev/video"):
        return text, False
    raise ConfigError(
        f"source camera device {device!r} is not an index, a URL ({', '.join(URL_SCHEMES)})"
        " or an existing file"
    )
