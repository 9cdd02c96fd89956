"""One WebRTC viewer's video: the loop's frames, H.264 at that viewer's bit rate, metadata alongside.

Frames come from the bus's ``video`` topic, the same messages ``/ws/video`` sends (JSON metadata +
JPEG), so every video path of the page takes the same frames from the same place. Each frame is
decoded once for all WebRTC viewers (``SharedDecoder``), then encoded by this viewer's own
``H264Encoder`` (Constrained Baseline, the viewer's bit rate cap, low-latency settings) and handed to
aiortc as an ``av.Packet``: aiortc only packetizes it (RTP, NACK retransmissions, RTCP); the
browser's REMB and PLI reach the encoder through ``rtc_feedback``.

Per frame, the metadata goes on the viewer's data channel *before* the frame's packets, as
``{"type": "frame", "pts": <90 kHz encoder timestamp>, ...the frame's metadata}``. The frame's RTP
timestamp is ``pts`` plus the RTP stream's random origin, so the page, which sees each painted frame's
``rtpTimestamp`` (``requestVideoFrameCallback``), learns that constant once and from then on finds
the exact metadata of each painted frame (web/js/webrtc.js).
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import av
import cv2
import numpy as np
from aiortc import MediaStreamTrack
from aiortc.mediastreams import MediaStreamError

from usvdash.api.video.rtc_feedback import RateFollower
from usvdash.pipeline.encode import decode_video_message
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.video.encoder import H264Encoder

log = logging.getLogger(__name__)
VIDEO_TOPIC = "video"  # the topic /ws/video streams
TIME_BASE = Fraction(1, 90000)


class SharedDecoder:
    """The newest ``video`` message decoded to BGR once, however many viewers encode it."""

    def __init__(self) -> None:
        self._message: bytes | None = None
        self._decoded: asyncio.Future[tuple[dict[str, Any], np.ndarray]] | None = None
        self.decodes = 0

    async def get(self, message: bytes) -> tuple[dict[str, Any], np.ndarray]:
        if self._message is not message or self._decoded is None:
            self._message = message
            self._decoded = asyncio.ensure_future(asyncio.to_thread(self._decode, message))
            self.decodes += 1
        return await asyncio.shield(self._decoded)

    @staticmethod
    def _decode(message: bytes) -> tuple[dict[str, Any], np.ndarray]:
        meta, jpeg = decode_video_message(message)
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise ValueError("the loop's JPEG could not be decoded")
        return meta, image


@dataclass
class TrackCounts:
    """What this viewer's track did (GET /api/webrtc/{peer_id}, tests, bench/bench_video.py)."""

    frames: int = 0
    bytes: int = 0
    keyframes: int = 0
    encode_s: float = 0.0  # encoder wall time, summed
    last_seq: int | None = None
    pictures_lost: int = 0  # PLI / FIR from the browser


class TrackerVideoTrack(MediaStreamTrack):
    """The loop's newest frames as H.264 packets for one peer; skips frames it cannot keep up with."""

    kind = "video"

    def __init__(self, bus: TelemetryBus, decoder: SharedDecoder, *, bitrate_bps: int, gop_frames: int,
                 framerate_hz: float, codec: str = "auto") -> None:
        super().__init__()
        self._frames: AsyncIterator[Any] = bus.stream(VIDEO_TOPIC)
        self._decoder = decoder
        self.encoder = H264Encoder(bitrate_bps=bitrate_bps, gop_frames=gop_frames, framerate_hz=framerate_hz,
                                   codec=codec, baseline=True)
        self.rate = RateFollower(cap_bps=bitrate_bps)
        self.channel: Any = None  # the peer's RTCDataChannel, once the page's arrives
        self.counts = TrackCounts()
        self._t0_s: float | None = None
        self._last_pts = -1

    async def recv(self) -> Any:
        while self.readyState == "live":
            try:
                message = await anext(self._frames)
            except StopAsyncIteration:
                break
            try:
                meta, image = await self._decoder.get(message)
            except ValueError:
                continue
            t_wall_s = float(meta.get("t_wall_s", time.time()))
            if self._t0_s is None:
                self._t0_s = t_wall_s
            pts = max(self._last_pts + 1, int(round((t_wall_s - self._t0_s) * 90000)))
            self._last_pts = pts
            t0 = time.perf_counter()
            access_unit = await asyncio.to_thread(self.encoder.encode, image, pts)
            self.counts.encode_s += time.perf_counter() - t0
            if not access_unit:
                continue
            self._send_meta({"type": "frame", "pts": pts, **meta})
            self.counts.frames += 1
            self.counts.bytes += len(access_unit)
            self.counts.keyframes += self.encoder.last_keyframe
            self.counts.last_seq = meta.get("seq")
            packet = av.Packet(access_unit)
            packet.pts = pts
            packet.time_base = TIME_BASE
            return packet
        raise MediaStreamError("the video track has ended")

    def set_cap(self, bitrate_bps: int) -> None:
        """The viewer's cap (the encoder reopens: the next frame is an IDR at the new rate)."""
        self.encoder.bitrate_bps = bitrate_bps
        self.rate.set_cap(bitrate_bps)

    def on_estimate(self, estimate_bps: int, now_s: float) -> None:
        """The browser's REMB: the encoder aims at what the link carries, never above the cap."""
        self._retarget(self.rate.target_bps, self.rate.on_estimate(estimate_bps, now_s),
                       f"the browser estimates {estimate_bps} bit/s")

    def on_loss(self, fraction_lost: float, now_s: float) -> None:
        """A receiver report: heavy loss cuts the target (``RateFollower.on_loss``)."""
        self._retarget(self.rate.target_bps, self.rate.on_loss(fraction_lost, now_s),
                       f"the browser lost {100 * fraction_lost:.0f} % of packets")

    def _retarget(self, before: int, target: int, why: str) -> None:
        if target != before:
            log.info("WebRTC viewer: %s; encoder target %d -> %d bit/s (cap %d)", why, before, target,
                     self.rate.cap_bps)
        self.encoder.set_target_bps(target)

    def on_picture_lost(self) -> None:
        """The browser's PLI / FIR: the next frame is an IDR."""
        self.encoder.request_keyframe()
        self.counts.pictures_lost += 1

    def _send_meta(self, meta: dict[str, Any]) -> None:
        channel = self.channel
        if channel is not None and channel.readyState == "open":
            channel.send(json.dumps(meta, separators=(",", ":")))

    def stop(self) -> None:
        super().stop()
        close = getattr(self._frames, "aclose", None)
        if close is not None:
            task = asyncio.ensure_future(close())
            task.add_done_callback(lambda t: t.exception() if not t.cancelled() else None)
        self.encoder.close()
