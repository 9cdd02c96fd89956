"""The fake autopilot's HTTP side: the camera as MJPEG, and ground truth for tests and demos.

``GET /stream.mjpg`` (``multipart/x-mixed-replace``, the newest frame each time, never a
backlog), ``GET /frame.jpg``, ``GET /truth`` and ``GET /log`` (JSON), ``POST /control``
(JSON: ``silent``, ``loss``, ``latency_s``, ``refuse_modes``) to inject link faults. Bound to
``127.0.0.1`` by default; it has no authentication, like a camera on the boat's own network.
"""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from usvdash.fakeap.server import FakeAutopilot

BOUNDARY = "usvdashframe"


def make_http_server(fake: FakeAutopilot, host: str, port: int) -> ThreadingHTTPServer:
    """A threading HTTP server for ``fake`` (call ``serve_forever`` in a thread)."""

    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: Any) -> None:  # quiet
            return

        def _json(self, body: Any, code: int = 200) -> None:
            data = json.dumps(body).encode()
            self.send_response(code)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def do_GET(self) -> None:
            path = self.path.split("?")[0]
            if path == "/truth":
                self._json(fake.truth())
            elif path == "/log":
                self._json(fake.log())
            elif path == "/frame.jpg":
                _, jpeg = fake.latest_jpeg(0, 5.0)
                if jpeg is None:
                    self._json({"detail": "no frame yet"}, 503)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "image/jpeg")
                self.send_header("Content-Length", str(len(jpeg)))
                self.end_headers()
                self.wfile.write(jpeg)
            elif path == "/stream.mjpg":
                self._stream()
            else:
                self._json({"detail": f"no such path {path}"}, 404)

        def do_POST(self) -> None:
            if self.path != "/control":
                self._json({"detail": f"no such path {self.path}"}, 404)
                return
            length = int(self.headers.get("Content-Length", "0"))
            try:
                body = json.loads(self.rfile.read(length) or b"{}")
                fake.set_faults(**body)
            except (ValueError, TypeError) as exc:
                self._json({"detail": str(exc)}, 422)
                return
            self._json({"ok": True, "link": fake.truth()["link"]})

        def _stream(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            self.send_header("Cache-Control", "no-store")
            self.send_header("Connection", "close")
            self.end_headers()
            seq = 0
            try:
                while not stop.is_set():
                    seq, jpeg = fake.latest_jpeg(seq, 1.0)
                    if jpeg is None:
                        continue
                    self.wfile.write(
                        f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                        f"Content-Length: {len(jpeg)}\r\n\r\n".encode() + jpeg + b"\r\n")
                    self.wfile.flush()
            except (BrokenPipeError, ConnectionResetError, OSError):
                return

    stop = threading.Event()
    server = ThreadingHTTPServer((host, port), Handler)
    server.daemon_threads = True
    server.stop_streams = stop  # type: ignore[attr-defined]
    return server
