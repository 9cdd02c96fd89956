"""``/ws/video``: newest frame only, and, for viewers that ack, adapted to each viewer's link.

Without ``?ack=1`` a viewer gets every newest frame at level 0 as fast as its socket takes them
(each send waits for the previous one, and the socket's send buffers are cut to 64 KiB, so a slow
or paused viewer skips frames, never queues them). With
``?ack=1`` the viewer answers each frame with ``{"type": "ack", "seq": n}`` and gets the level,
rate and window its ``ViewerFlow`` chooses (usvdash/api/video/flow.py); the encodings per level
come from the app's shared ``VideoLadder``. Messages from the viewer are small text: a binary
frame closes the socket with 1003, a message over 256 bytes with 1009, and acks or other messages
over ``api.limits.socket_message`` with 1008 (1013 over everyone's share).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import math
import time
from dataclasses import dataclass, field

from fastapi import WebSocket

from usvdash.api.admission import first_of, message_allowed, read_messages, receive_text
from usvdash.api.send_buffer import limit_send_buffer
from usvdash.api.video import VideoLadder, ViewerFlow
from usvdash.pipeline.telemetry import TelemetryBus

MAX_VIEWER_MESSAGE_BYTES = 256
NON_ACK_BUFFER_BYTES = 65536
_ids = itertools.count(1)


@dataclass(eq=False)
class ViewerStats:
    """What one viewer got (read by tests and bench/bench_load.py through ``app.state.viewers``)."""

    adaptive: bool
    flow: ViewerFlow | None = None
    frames_sent: int = 0
    bytes_sent: int = 0
    acks: int = 0
    ages_s: list[float] = field(default_factory=list)  # age at ack, newest last (bounded)


class FrameFanout:
    """One watcher of the loop's ``video`` topic that wakes every adaptive viewer (not one each)."""

    def __init__(self, bus: TelemetryBus) -> None:
        self.bus = bus
        self._events: set[asyncio.Event] = set()
        self._task: asyncio.Task | None = None

    def add(self, event: asyncio.Event) -> None:
        self._events.add(event)
        if self._task is None or self._task.done():
            self._task = asyncio.create_task(self._run())

    def discard(self, event: asyncio.Event) -> None:
        self._events.discard(event)

    async def _run(self) -> None:
        async for _ in self.bus.stream("video"):
            for event in tuple(self._events):
                event.set()


async def stream_video(ws: WebSocket, client_id: str, *, adaptive: bool) -> None:
    bus = ws.app.state.loop.bus
    viewers: dict[int, ViewerStats] = ws.app.state.viewers
    viewer_id = next(_ids)
    stats = viewers[viewer_id] = ViewerStats(adaptive=adaptive)
    try:
        if not adaptive:
            await _newest_only(ws, bus, stats, client_id)
            return
        state = ws.app.state
        if getattr(state, "video_fanout", None) is None or state.video_fanout.bus is not bus:
            state.video_fanout = FrameFanout(bus)
        await _adaptive(ws, bus, state.ladder, state.video_fanout, stats, client_id)
    finally:
        viewers.pop(viewer_id, None)


async def _newest_only(ws: WebSocket, bus: TelemetryBus, stats: ViewerStats, client: str) -> None:
    """A viewer without acks: the newest frame whenever its socket takes one. The socket's send
    buffers are cut to ``NON_ACK_BUFFER_BYTES`` (``limit_send_buffer``), so a viewer that stops
    reading holds a few frames in flight, not megabytes, and gets fresh frames when it reads
    again. Its messages (none are expected) are read too: binary closes with 1003."""
    limit_send_buffer(ws, NON_ACK_BUFFER_BYTES)

    async def send_frames() -> None:
        async for message in bus.stream("video"):
            await ws.send_bytes(message)
            stats.frames_sent += 1
            stats.bytes_sent += len(message)

    await first_of(send_frames(), read_messages(ws, client, where="/ws/video"))


async def _adaptive(ws: WebSocket, bus: TelemetryBus, ladder: VideoLadder, fanout: FrameFanout,
                    stats: ViewerStats, client: str) -> None:
    flow = stats.flow = ViewerFlow(time.time())
    wake = asyncio.Event()
    rendered: dict[int, float] = {}  # seq -> t_wall_s of the frames in flight

    async def read_acks() -> None:
        while True:
            text = await receive_text(ws, max_bytes=MAX_VIEWER_MESSAGE_BYTES, where="/ws/video")
            if text is None:
                return
            seq = _ack_seq(text)
            if not await message_allowed(ws, client, "ack" if seq is not None else "other"):
                return
            if seq is not None:
                now = time.time()
                t_rendered = rendered.get(seq)
                flow.acked(seq, t_rendered, now)
                stats.acks += 1
                if t_rendered is not None:
                    stats.ages_s.append(now - t_rendered)
                    if len(stats.ages_s) > 2000:
                        del stats.ages_s[:1000]
                for s in [s for s in rendered if s <= seq]:
                    del rendered[s]
                wake.set()

    async def send_frames() -> None:
        sent_version = 0
        while True:
            wake.clear()  # before reading the state: a wake-up after this is never lost
            now = time.time()
            wait = flow.wait_s(now)
            version = bus.version("video")
            if version > sent_version and wait <= 0:
                sent_version = version
                message = bus.latest("video")
                meta = ladder.meta(message)
                data = await ladder.get(message, int(meta["seq"]), flow.level)
                await ws.send_bytes(data)
                flow.sent(int(meta["seq"]), len(data), time.time())
                rendered[int(meta["seq"])] = float(meta["t_wall_s"])
                stats.frames_sent += 1
                stats.bytes_sent += len(data)
                continue
            if math.isinf(wait):
                flow.stalled(now)
                timeout: float | None = 0.5  # look again: stalled() may step down while no ack comes
            else:
                timeout = wait if version > sent_version else None
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(wake.wait(), timeout)

    fanout.add(wake)
    tasks = [asyncio.create_task(t()) for t in (read_acks, send_frames)]
    try:
        done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for task in done:
            task.result()  # re-raise a send error, e.g. the peer went away
    finally:
        fanout.discard(wake)
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(BaseException):
                await task


def _ack_seq(text: str) -> int | None:
    try:
        message = json.loads(text)
    except ValueError:
        return None
    if isinstance(message, dict) and message.get("type") == "ack":
        seq = message.get("seq")
        if isinstance(seq, int) and not isinstance(seq, bool):
            return seq
    return None
