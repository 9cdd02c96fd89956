"""The per-viewer flow controller (fake clock) and the shared ladder of encodings."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import cv2
import numpy as np

from usvdash.api.video import LEVELS, VideoLadder, ViewerFlow
from usvdash.api.video.ladder import frame_meta
from usvdash.pipeline.encode import decode_video_message, encode_video_message


def _drive(flow: ViewerFlow, seconds: float, *, fps: float, one_way_s: float, link_bps: float,
           size_at_level: Callable[[int], float]) -> float:
    """Simulate a link: each frame is acked one-way + transfer + queue later. Returns the end time."""
    t, seq, link_free = 0.0, 0, 0.0
    pending: list[tuple[float, int, float]] = []  # (ack time, seq, rendered)
    end = seconds
    while t < end:
        for ack_t, s, rendered in [p for p in pending if p[0] <= t]:
            flow.acked(s, rendered, ack_t)
            pending.remove((ack_t, s, rendered))
        if flow.wait_s(t) <= 0:
            seq += 1
            size = round(size_at_level(flow.level))  # whole bytes, as a real frame has
            start = max(t, link_free)
            link_free = start + size / link_bps
            flow.sent(seq, size, t)
            pending.append((link_free + 2 * one_way_s, seq, t))
        t += 1.0 / fps
    return t


def test_a_fast_link_stays_at_full_quality() -> None:
    flow = ViewerFlow(0.0)
    _drive(flow, 20, fps=30, one_way_s=0.001, link_bps=50e6, size_at_level=lambda k: 18000 * LEVELS[k].size_ratio)
    assert flow.level == 0 and flow.steps == [(0.0, 0)]


def test_a_slow_link_steps_down_and_keeps_the_age_bounded() -> None:
    flow = ViewerFlow(0.0)
    _drive(flow, 30, fps=30, one_way_s=0.1, link_bps=125000, size_at_level=lambda k: 18000 * LEVELS[k].size_ratio)
    assert flow.level >= 2  # 320x240 or smaller fits 1 Mbit/s at its rate
    assert flow.age_s is not None and flow.age_s < 0.6
    assert len(flow.in_flight) <= 8


def test_a_link_that_gets_better_is_probed_back_up() -> None:
    flow = ViewerFlow(0.0, level=4)
    _drive(flow, 30, fps=30, one_way_s=0.001, link_bps=50e6, size_at_level=lambda k: 18000 * LEVELS[k].size_ratio)
    assert flow.level == 0


def test_a_viewer_that_never_acks_gets_at_most_a_window_of_frames() -> None:
    flow = ViewerFlow(0.0)
    sent = 0
    for i in range(100):
        if flow.wait_s(i / 30) <= 0:
            flow.sent(i, 18000, i / 30)
            sent += 1
    assert sent == flow.max_in_flight == 2


def _message(seq: int) -> bytes:
    image: np.ndarray = np.random.default_rng(seq).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    image = cv2.GaussianBlur(image, (9, 9), 3)
    meta = {"seq": seq, "t_wall_s": 1.0, "width": 640, "height": 480, "box": [10, 10, 50, 40]}
    return encode_video_message(image, meta, 80)


def test_the_ladder_encodes_once_per_frame_and_level_for_any_number_of_viewers() -> None:
    ladder = VideoLadder()
    message = _message(7)

    async def viewers() -> list[bytes]:
        return await asyncio.gather(*(ladder.get(message, 7, level) for level in (2, 2, 2, 4, 4, 0)))

    out = asyncio.run(viewers())
    assert ladder.encodes == [0, 0, 1, 0, 1]
    assert out[0] is out[1] is out[2] and out[5] is message
    meta, jpeg = decode_video_message(out[0])
    assert meta["width"] == 640 and meta["box"] == [10, 10, 50, 40] and meta["level"] == 2  # frame's own
    decoded = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert decoded is not None and decoded.shape == (240, 320, 3)
    assert len(out[3]) < len(out[0]) < len(message)
    assert frame_meta(out[3])["seq"] == 7
