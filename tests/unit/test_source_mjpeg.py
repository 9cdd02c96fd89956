"""The ``mjpeg`` source against a real HTTP server on 127.0.0.1 serving multipart JPEGs."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import cv2
import numpy as np
import pytest

from usvdash.errors import ConfigError
from usvdash.pipeline.sources import make_source
from usvdash.pipeline.sources.mjpeg import MjpegSource


def jpeg(value: int) -> bytes:
    image = np.full((48, 64, 3), value, np.uint8)
    ok, buf = cv2.imencode(".jpg", image)
    assert ok
    return buf.tobytes()


@pytest.fixture
def server() -> Iterator[tuple[str, dict[str, Any]]]:
    """Serves 5 frames of grey levels 10, 60, ... then closes the stream; counts connections."""
    state: dict[str, Any] = {"connections": 0}

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:
            return

        def do_GET(self) -> None:
            state["connections"] += 1
            self.send_response(200)
            self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=f")
            self.end_headers()
            for i in range(5):
                data = jpeg(10 + 50 * i)
                self.wfile.write(b"--f\r\nContent-Type: image/jpeg\r\nContent-Length: "
                                 + str(len(data)).encode() + b"\r\n\r\n" + data + b"\r\n")
                self.wfile.flush()
                time.sleep(0.02)

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/stream.mjpg", state
    httpd.shutdown()
    httpd.server_close()


def test_newest_frame_only_with_intrinsics_and_reconnects(server: tuple[str, dict[str, Any]]) -> None:
    url, state = server
    src = make_source("mjpeg", url=url, hfov_deg=60.0, reconnect_s=0.1)
    assert isinstance(src, MjpegSource)
    try:
        deadline = time.monotonic() + 5
        while src.frames_received < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        frame = src.read()
        assert frame is not None
        assert frame.image.shape == (48, 64, 3)
        assert abs(int(frame.image.mean()) - 210) <= 3  # the newest (fifth) frame, not the first
        assert frame.intrinsics.width_px == 64 and frame.intrinsics.fx_px == pytest.approx(
            32 / np.tan(np.radians(30)))
        assert src.read() is None  # nothing new since
        assert src.frames_dropped >= 1  # frames nobody read were skipped, not queued
        deadline = time.monotonic() + 5
        while state["connections"] < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert state["connections"] >= 2 and src.reconnects >= 1  # the closed stream reopened
    finally:
        src.close()
    assert src.ended


def test_bad_urls_are_refused() -> None:
    with pytest.raises(ConfigError, match="source mjpeg url must start with http:// or https://"):
        MjpegSource(url="rtsp://camera/stream")
