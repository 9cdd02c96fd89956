"""QGroundControl's UDP H.264 pipeline, run with GStreamer's own elements (gst-launch-1.0).

``udpsrc ! application/x-rtp ! rtph264depay ! h264parse ! avdec_h264`` is what QGroundControl
builds for a "udp://" stream (its GstVideoReceiver); here the decoded frames go out as raw I420
(the decoder's own format, no conversion) on stdout, where a thread counts them and keeps every
``keep_every``-th, as BGR, for comparison. The socket buffer is 4 MiB: on a loaded test machine
the pipeline's one thread may pause longer than the default 208 KiB lasts at 2 Mbit/s bursts.
"""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import threading
import time

import cv2
import numpy as np

ELEMENTS = ("udpsrc", "rtph264depay", "h264parse", "avdec_h264", "fdsink")
DEBIAN_PACKAGES = ("gstreamer1.0-tools gstreamer1.0-plugins-base gstreamer1.0-plugins-good"
                   " gstreamer1.0-plugins-bad gstreamer1.0-libav")


def missing() -> str | None:
    """Why the pipeline cannot run here (for a skip), or None."""
    if shutil.which("gst-launch-1.0") is None or shutil.which("gst-inspect-1.0") is None:
        return f"gst-launch-1.0 not found (Debian: apt-get install {DEBIAN_PACKAGES})"
    absent = [e for e in ELEMENTS if subprocess.run(["gst-inspect-1.0", e], capture_output=True,
                                                    timeout=30).returncode != 0]
    if absent:
        return f"GStreamer elements missing: {', '.join(absent)} (Debian: apt-get install {DEBIAN_PACKAGES})"
    return None


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _udp_bound(port: int) -> bool:
    """Whether something listens on UDP ``port`` (Linux: /proc/net/udp, ports in hex)."""
    with open("/proc/net/udp") as f:
        return any(line.split()[1].endswith(f":{port:04X}") for line in f.readlines()[1:])


class GstH264Receiver:
    """The pipeline on 127.0.0.1:``port`` until ``stop()``; ``count`` frames decoded so far."""

    def __init__(self, port: int, width_px: int, height_px: int, keep_every: int = 30) -> None:
        self.port, self.shape = port, (height_px * 3 // 2, width_px)  # I420: Y, then U and V at 1/4
        self.keep_every = keep_every
        self.count = 0
        self.kept: list[np.ndarray] = []
        caps = "application/x-rtp,media=video,clock-rate=90000,encoding-name=H264,payload=96"
        self.proc = subprocess.Popen(
            ["gst-launch-1.0", "-q", "-e", "udpsrc", f"port={port}", "address=127.0.0.1", f"caps={caps}",
             "buffer-size=4194304", "!", "rtph264depay", "!", "h264parse", "!", "avdec_h264", "!",
             "video/x-raw,format=I420", "!", "fdsink", "fd=1", "sync=false"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        deadline = time.monotonic() + 15.0
        while not _udp_bound(port):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.stop()
                raise RuntimeError(f"gst-launch-1.0 did not listen on UDP {port}: {self.errors()}")
            time.sleep(0.05)

    def _read(self) -> None:
        assert self.proc.stdout is not None
        size = int(np.prod(self.shape))
        while True:
            buf = self.proc.stdout.read(size)
            if len(buf) < size:
                return
            if self.count % self.keep_every == 0:
                i420 = np.frombuffer(buf, np.uint8).reshape(self.shape)
                self.kept.append(cv2.cvtColor(i420, cv2.COLOR_YUV2BGR_I420))
            self.count += 1

    def settle(self, quiet_s: float = 1.0, limit_s: float = 10.0) -> None:
        """Wait until no frame has come for ``quiet_s`` (the decoder's queue drained), at most ``limit_s``."""
        deadline = time.monotonic() + limit_s
        last, since = self.count, time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - since < quiet_s:
            time.sleep(0.05)
            if self.count != last:
                last, since = self.count, time.monotonic()

    def errors(self) -> str:
        if self.proc.poll() is None or self.proc.stderr is None or self.proc.stderr.closed:
            return ""
        return self.proc.stderr.read().decode(errors="replace")[-500:]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # -e: end of stream, the pipeline flushes
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._reader.join(timeout=5)
        for pipe in (self.proc.stdout, self.proc.stderr):
            if pipe is not None:
                pipe.close()
