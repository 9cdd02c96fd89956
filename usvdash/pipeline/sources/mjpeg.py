"""An MJPEG stream over HTTP (``multipart/x-mixed-replace``), newest frame only.

IP cameras, companion-computer camera servers and ``usvdash fake-autopilot`` serve this. A
reader thread parses the parts and decodes only the newest JPEG when ``read()`` asks, so a
slow tracker skips frames instead of working through a backlog (``frames_dropped`` counts
them). A dropped connection is reopened every ``reconnect_s``.
"""

from __future__ import annotations

import logging
import threading
import time
import urllib.request
from typing import Any

import cv2
import numpy as np

from usvdash.errors import ConfigError
from usvdash.pipeline.sources.base import SourceBase, check_hfov, intrinsics_for
from usvdash.types import CameraFrame, CameraIntrinsics

log = logging.getLogger(__name__)


class MjpegSource(SourceBase):
    """Frames from an MJPEG URL.

    Args:
        url: ``http://host:port/path`` of the stream.
        hfov_deg: horizontal field of view, for the pinhole intrinsics without a calibration.
        intrinsics: a calibration at the stream's resolution (replaces ``hfov_deg``).
        reconnect_s: wait this long before reopening a dropped stream.
        timeout_s: socket timeout of the HTTP connection.
    """

    def __init__(self, *, url: str, hfov_deg: float = 60.0, intrinsics: CameraIntrinsics | None = None,
                 reconnect_s: float = 1.0, timeout_s: float = 5.0) -> None:
        super().__init__()
        if not url.startswith(("http://", "https://")):
            raise ConfigError(f"source mjpeg url must start with http:// or https://, got {url!r}")
        self.url = url
        self.hfov_deg = check_hfov(hfov_deg)
        self._given = intrinsics
        self.reconnect_s, self.timeout_s = float(reconnect_s), float(timeout_s)
        self._lock = threading.Lock()
        self._jpeg: bytes | None = None
        self._new = False
        self.frames_received = 0
        self.frames_dropped = 0
        self.reconnects = 0
        self._intrinsics: CameraIntrinsics | None = None
        self._thread = threading.Thread(target=self._run, name="mjpeg-reader", daemon=True)
        self._thread.start()

    def read(self) -> CameraFrame | None:
        with self._lock:
            if not self._new or self._jpeg is None:
                return None
            jpeg, self._new = self._jpeg, False
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            return None
        h, w = image.shape[:2]
        k = self._intrinsics
        if k is None or (k.width_px, k.height_px) != (w, h):
            k = self._intrinsics = intrinsics_for(w, h, self.hfov_deg, self._given)
        return CameraFrame(image, time.monotonic(), k)

    def close(self) -> None:
        super().close()
        self._thread.join(timeout=self.timeout_s + 1.0)

    # ------------------------------------------------------------------ the reader thread
    def _run(self) -> None:
        while not self.closed:
            try:
                with urllib.request.urlopen(self.url, timeout=self.timeout_s) as response:
                    self._parse(response)
            except (OSError, ValueError) as exc:
                if self.closed:
                    return
                log.debug("mjpeg %s: %s", self.url, exc)
            if self.closed:
                return
            self.reconnects += 1
            self._closed.wait(self.reconnect_s)

    def _parse(self, response: Any) -> None:
        while not self.closed:
            line = response.readline()
            if not line:
                return  # the server closed the stream
            if not line.lower().startswith(b"content-length:"):
                continue
            length = int(line.split(b":", 1)[1])
            while response.readline() not in (b"\r\n", b"\n", b""):
                pass  # the rest of the part's headers
            jpeg = response.read(length)
            if len(jpeg) < length:
                return
            with self._lock:
                if self._new:
                    self.frames_dropped += 1
                self._jpeg, self._new = jpeg, True
                self.frames_received += 1
