"""The H.264/RTP stream as QGroundControl plays it: GStreamer's own elements decode what usvdash sends.

The frames are the simulator's camera, published on the loop's bus as the loop does; the stream's
thread encodes and sends them to 127.0.0.1. The window is the issue's 20 s at the camera's 30 fps.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from usvdash.config import load_settings
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.sim.backend import SimBackend
from usvdash.types import Thrust
from usvdash.video.frame import FRAME_TOPIC, TrackerFrame

from .gst_receiver import GstH264Receiver, free_udp_port, missing

pytest.importorskip("av", reason="PyAV (usvdash[video]) is not installed")
WHY_NOT = missing()
pytestmark = pytest.mark.skipif(WHY_NOT is not None, reason=WHY_NOT or "")

WINDOW_S, FPS = 20.0, 30.0


def sim_frames(n: int) -> list[np.ndarray]:
    """``n`` consecutive camera frames of the default scene, the boat moving."""
    backend = SimBackend(load_settings(**{"sim.sea.state": "moderate"}))
    frames = []
    for _ in range(n):
        backend.advance(Thrust(40.0, 40.0), 1.0 / FPS)
        frame = backend.frames.read()
        assert frame is not None
        frames.append(frame.image)
    backend.close()
    return frames


def best_psnr_db(decoded: np.ndarray, sources: list[np.ndarray]) -> float:
    """PSNR against the source frame it came from (the best match: frames repeat and drift slowly)."""
    return max(float(cv2.PSNR(decoded, s)) for s in sources)


@pytest.mark.timeout(180)
def test_qgroundcontrol_pipeline_decodes_95_percent_at_30_db() -> None:
    from usvdash.video.stream import RtpVideoStream

    sources = sim_frames(90)  # 3 s of scene, looped over the window
    height, width = sources[0].shape[:2]
    port = free_udp_port()
    receiver = GstH264Receiver(port, width, height)
    bus = TelemetryBus()
    stream = RtpVideoStream(bus, "127.0.0.1", port)  # the default bit rate and GOP
    try:
        t0 = time.monotonic()
        published = 0
        while published < int(WINDOW_S * FPS):  # paced like a 30 fps camera
            bus.publish(FRAME_TOPIC, TrackerFrame(published, time.time(), sources[published % len(sources)]))
            published += 1
            delay = t0 + published / FPS - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        receiver.settle()
    finally:
        stream.close()
        receiver.stop()
        bus.close()
    sent = stream.counts.frames_sent
    print(f"published {published}, sent {sent} (skipped {stream.counts.frames_skipped}), decoded "
          f"{receiver.count}, {stream.sender.sent_bytes * 8 / WINDOW_S / 1e3:.0f} kbit/s, encoder "
          f"{stream.encoder.codec_name}, keyframes {stream.counts.keyframes}")
    assert stream.counts.encode_errors == 0 and stream.sender.failed_packets == 0
    assert sent >= 0.5 * published, "the encoder thread kept up with less than half the frames"
    assert receiver.count >= 0.95 * sent, f"decoded {receiver.count} of {sent} frames sent"
    assert receiver.count <= sent
    psnrs = [best_psnr_db(frame, sources) for frame in receiver.kept]
    print("PSNR dB of every 30th decoded frame:", " ".join(f"{p:.1f}" for p in psnrs))
    assert len(psnrs) >= 10 and min(psnrs) >= 30.0


@pytest.mark.timeout(60)
def test_newest_frame_only_when_frames_come_faster_than_encodes() -> None:
    from usvdash.video.stream import RtpVideoStream

    sources = sim_frames(2)
    port = free_udp_port()
    bus = TelemetryBus()
    stream = RtpVideoStream(bus, "127.0.0.1", port, gop_frames=5)
    try:
        for k in range(200):  # a burst: far faster than any encoder
            bus.publish(FRAME_TOPIC, TrackerFrame(k, time.time(), sources[k % 2]))
        deadline = time.monotonic() + 20
        while stream.counts.last_seq != 199 and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        stream.close()
        bus.close()
    counts = stream.counts
    assert counts.last_seq == 199, counts  # the newest frame is always sent
    assert counts.frames_sent + counts.frames_skipped == 200
    assert counts.frames_skipped > 0, counts  # old frames were dropped, not queued
