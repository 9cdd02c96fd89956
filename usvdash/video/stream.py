"""One camera's H.264 stream to a ground station, encoded on its own thread.

The loop publishes each frame on the bus (``FRAME_TOPIC``) and goes on: publishing costs a
reference store, so the control loop's period never depends on the stream or its viewers. This
thread wakes on each publish, takes the newest frame only (frames that came while it was busy
are skipped and counted), encodes it and sends its RTP packets to ``host:port``.
"""

from __future__ import annotations

import logging
import random
import threading
import time
from dataclasses import dataclass
from typing import Any

from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.video.advert import VideoAdvert
from usvdash.video.encoder import H264Encoder
from usvdash.video.frame import FRAME_TOPIC, TrackerFrame
from usvdash.video.rtp import RtpH264Packetizer, UdpSender

log = logging.getLogger(__name__)


@dataclass
class StreamCounts:
    """What the stream did (tests and the status line read it)."""

    frames_sent: int = 0
    frames_skipped: int = 0  # published while the encoder was busy: never encoded
    encode_errors: int = 0
    keyframes: int = 0
    last_seq: int | None = None  # the newest frame sent


class RtpVideoStream:
    """H.264/RTP of the bus's frames to ``host:port`` until ``close()``.

    Args:
        bus: the loop's telemetry bus (frames on ``FRAME_TOPIC``).
        host, port: where the datagrams go (QGroundControl listens on UDP 5600).
        bitrate_bps, gop_frames, framerate_hz, codec: the encoder's (``H264Encoder``).
        hfov_deg: the camera's horizontal field of view, for the advert.
    """

    def __init__(self, bus: TelemetryBus, host: str, port: int, *, bitrate_bps: int = 2_000_000,
                 gop_frames: int = 15, framerate_hz: float = 30.0, codec: str = "auto",
                 hfov_deg: float = 0.0) -> None:
        self.bus = bus
        self.host, self.port = host, int(port)
        self.hfov_deg = float(hfov_deg)
        self.encoder = H264Encoder(bitrate_bps=bitrate_bps, gop_frames=gop_frames,
                                   framerate_hz=framerate_hz, codec=codec)
        self.packetizer = RtpH264Packetizer()
        self.sender = UdpSender(host, port)
        self.counts = StreamCounts()
        self._size: tuple[int, int] = (0, 0)
        self._t0_s: float | None = None
        self._ts_base = random.getrandbits(31)  # RFC 3550: a random first timestamp
        self._wake = threading.Event()
        self._stop = threading.Event()
        bus.on(FRAME_TOPIC)(self._on_frame)
        self._thread = threading.Thread(target=self._run, name="video-rtp", daemon=True)
        self._thread.start()

    def advert(self) -> VideoAdvert:
        """The stream as VIDEO_STREAM_INFORMATION describes it (size 0x0 before the first frame)."""
        return VideoAdvert(uri=f"udp://0.0.0.0:{self.port}", kind="rtpudp", width_px=self._size[0],
                           height_px=self._size[1], framerate_hz=self.encoder.framerate_hz,
                           bitrate_bps=self.encoder.bitrate_bps, hfov_deg=self.hfov_deg,
                           running=self._thread.is_alive() and not self._stop.is_set())

    def close(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        self._wake.set()
        self.bus.remove_callback(FRAME_TOPIC, self._on_frame)
        self._thread.join(timeout_s)
        self.sender.close()
        self.encoder.close()

    def _on_frame(self, _frame: Any) -> None:  # on the bus's dispatcher thread: only a wake-up
        self._wake.set()

    def _run(self) -> None:
        seen = self.bus.version(FRAME_TOPIC)
        if seen:
            seen -= 1  # a frame already there is sent first
        while not self._stop.is_set():
            self._wake.wait(0.5)
            self._wake.clear()
            version = self.bus.version(FRAME_TOPIC)
            if version == seen or self._stop.is_set():
                continue
            self.counts.frames_skipped += max(0, version - seen - 1)
            seen = version
            frame = self.bus.latest(FRAME_TOPIC)
            if isinstance(frame, TrackerFrame):
                self._send(frame)

    def _send(self, frame: TrackerFrame) -> None:
        if self._t0_s is None:
            self._t0_s = frame.t_wall_s
        pts = int(round((frame.t_wall_s - self._t0_s) * 90000))
        try:
            access_unit = self.encoder.encode(frame.image_bgr, pts)
        except Exception:
            self.counts.encode_errors += 1
            if self.counts.encode_errors <= 3:
                log.exception("H.264 encoding of frame %d failed", frame.seq)
            time.sleep(0.05)  # an encoder that keeps failing must not spin
            return
        if not access_unit:
            return
        height, width = frame.image_bgr.shape[:2]
        self._size = (width, height)
        self.counts.keyframes += self.encoder.last_keyframe
        self.sender.send(self.packetizer.packets(access_unit, pts + self._ts_base))
        self.counts.frames_sent += 1
        self.counts.last_seq = frame.seq
