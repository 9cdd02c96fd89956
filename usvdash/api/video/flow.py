"""Per-viewer adaptation of the video to that viewer's link (quality, size and rate).

A viewer that opens ``/ws/video?ack=1`` answers each frame with ``{"type": "ack", "seq": n}``.
From the acks the server measures, on its own clock, for that viewer only:

- frame age at ack: ``t_ack - t_rendered`` (the picture's age plus the ack's way back);
- queueing: that age minus the smallest age seen in the last ``BASE_WINDOW_S`` (the link's
  propagation and minimum transfer time), which grows as soon as frames queue anywhere;
- throughput: bytes acked per second over the last ``RATE_WINDOW_S``.

Frames in flight (sent, not acked) are capped at twice the measured bandwidth-delay product
(at least 2 frames, at most 8), so nothing queues beyond that however deep the buffers of the
link are; only the newest frame is ever sent. The level steps down when
the age or the queueing passes its bound, straight to the best level the measured throughput
carries; it steps up one level after ``UP_AFTER_S`` of short queues, and a step up that fails
doubles the wait before the next try (at most ``UP_AFTER_MAX_S``), as adaptive-bitrate players do.
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from dataclasses import dataclass


@dataclass(frozen=True)
class Level:
    """One rung of the ladder. ``quality=None`` and ``reduce=1``: the loop's own encoding."""

    reduce: int  # image size divisor: 1, 2 or 4 (JPEG's scaled decode does these cheaply)
    quality: int | None
    max_fps: float
    size_ratio: float  # typical size relative to level 0, until measured


LEVELS: tuple[Level, ...] = (
    Level(1, None, 30.0, 1.0),  # 640x480 at api.jpeg_quality (80): ~18 kB in the simulator
    Level(1, 50, 30.0, 0.6),    # ~11 kB
    Level(2, 60, 15.0, 0.27),   # 320x240: ~5 kB
    Level(2, 40, 10.0, 0.22),   # ~4 kB
    Level(4, 45, 5.0, 0.11),    # 160x120: ~2 kB
)

TARGET_AGE_S = 0.6      # step down when the smoothed age at ack passes this ...
MAX_QUEUE_S = 0.25      # ... or the queueing delay does
UP_QUEUE_S = 0.08       # step up only while queueing stays under this
UP_AFTER_S = 3.0
UP_AFTER_MAX_S = 30.0
HOLD_AFTER_DOWN_S = 1.0  # let a step down take effect before judging again
BASE_WINDOW_S = 10.0
RATE_WINDOW_S = 2.0
MIN_IN_FLIGHT, MAX_IN_FLIGHT = 2, 8
RATE_SLACK = 0.8
EWMA = 0.3


class ViewerFlow:
    """The flow state of one viewer. Pure: every method takes the time (monotonic seconds)."""

    def __init__(self, now_s: float, level: int = 0) -> None:
        self.level = level
        self.in_flight: OrderedDict[int, tuple[float, int]] = OrderedDict()  # seq -> (sent_s, bytes)
        self.age_s: float | None = None     # smoothed age at ack
        self.queue_s: float = 0.0           # smoothed queueing delay
        self.rtt_s: float | None = None     # smallest send-to-ack time seen
        self._base: deque[tuple[float, float]] = deque()   # (t, age), ages increasing: window minimum
        self._acked: deque[tuple[float, int]] = deque()    # (t, bytes) for throughput
        self._acked_bytes = 0
        self._last_sent_s = -math.inf
        self._changed_s = now_s
        self._calm_since_s = now_s
        self._up_after_s = UP_AFTER_S
        self._probe_until_s = -math.inf
        self.steps: list[tuple[float, int]] = [(now_s, level)]

    # ------------------------------------------------------------------ what to send, when
    @property
    def max_in_flight(self) -> int:
        """Frames in flight: enough to fill one round trip at the level's rate, 2..8."""
        fps = LEVELS[self.level].max_fps
        rtt = self.rtt_s if self.rtt_s is not None else 0.0
        return max(MIN_IN_FLIGHT, min(MAX_IN_FLIGHT, math.ceil(rtt * fps) + 1))

    def max_in_flight_bytes(self, now_s: float) -> float:
        """Bytes in flight: twice the measured bandwidth-delay product (BBR's rule), or 2 frames."""
        rate = self.throughput_bps(now_s)
        rtt = self.rtt_s if self.rtt_s is not None else 0.0
        return 2.0 * rate * rtt

    def wait_s(self, now_s: float) -> float:
        """Seconds until the next frame may go (0: now; inf: the window is full, wait for an ack)."""
        n = len(self.in_flight)
        if n >= self.max_in_flight:
            return math.inf
        if n >= MIN_IN_FLIGHT:
            in_flight_bytes = sum(b for _, b in self.in_flight.values())
            if in_flight_bytes >= self.max_in_flight_bytes(now_s):
                return math.inf
        # 80 % of the level's frame interval: with exactly 1/fps, a 30 fps level behind a 30 fps
        # camera would hold each early-arriving frame back, and that delay never drains.
        return max(0.0, self._last_sent_s + RATE_SLACK / LEVELS[self.level].max_fps - now_s)

    def sent(self, seq: int, nbytes: int, now_s: float) -> None:
        self.in_flight[seq] = (now_s, nbytes)
        self._last_sent_s = now_s

    # ------------------------------------------------------------------ feedback
    def acked(self, seq: int, rendered_s: float | None, now_s: float) -> None:
        """An ack for ``seq`` (and so for every earlier frame: one ordered stream).

        Args:
            seq: the frame's ``seq``.
            rendered_s: when the frame was rendered, on the same monotonic clock; None if unknown.
            now_s: when the ack arrived.
        """
        if seq not in self.in_flight:
            return
        while self.in_flight:
            s, (sent_s, nbytes) = self.in_flight.popitem(last=False)
            self._acked.append((now_s, nbytes))
            self._acked_bytes += nbytes
            if s == seq:
                rtt = now_s - sent_s
                self.rtt_s = rtt if self.rtt_s is None else min(self.rtt_s, rtt)
                break
        if rendered_s is not None:
            age = max(0.0, now_s - rendered_s)
            while self._base and self._base[-1][1] >= age:  # sliding-window minimum, O(1) amortised
                self._base.pop()
            self._base.append((now_s, age))
            while now_s - self._base[0][0] > BASE_WINDOW_S:
                self._base.popleft()
            base = self._base[0][1]
            self.age_s = age if self.age_s is None else (1 - EWMA) * self.age_s + EWMA * age
            self.queue_s = (1 - EWMA) * self.queue_s + EWMA * (age - base)
        self._decide(now_s)

    def throughput_bps(self, now_s: float) -> float:
        """Bytes per second acked over the last ``RATE_WINDOW_S`` (the link's rate when it is full)."""
        while self._acked and now_s - self._acked[0][0] > RATE_WINDOW_S:
            self._acked_bytes -= self._acked.popleft()[1]
        if not self._acked:
            return 0.0
        span = max(now_s - self._acked[0][0], 1.0 / LEVELS[self.level].max_fps, 0.25)
        return self._acked_bytes / span

    def stalled(self, now_s: float) -> None:
        """Called while the window is full: the oldest frame in flight ages too (no ack to wait for)."""
        if self.in_flight:
            oldest_sent, _ = next(iter(self.in_flight.values()))
            if now_s - oldest_sent > TARGET_AGE_S * 2:
                self._decide(now_s, congested=True)

    # ------------------------------------------------------------------ the decision
    def _decide(self, now_s: float, congested: bool = False) -> None:
        congested = congested or (self.age_s or 0.0) > TARGET_AGE_S or self.queue_s > MAX_QUEUE_S
        if congested:
            self._calm_since_s = now_s
            if now_s - self._changed_s < HOLD_AFTER_DOWN_S or self.level == len(LEVELS) - 1:
                return
            if now_s < self._probe_until_s:  # the last step up did not hold: wait longer next time
                self._up_after_s = min(self._up_after_s * 2, UP_AFTER_MAX_S)
            self._set(self._fitting_level(now_s), now_s)
            return
        if self.queue_s > UP_QUEUE_S:
            self._calm_since_s = now_s
            return
        if self.level > 0 and now_s - self._calm_since_s >= self._up_after_s \
                and now_s - self._changed_s >= self._up_after_s:
            self._set(self.level - 1, now_s)
            self._probe_until_s = now_s + self._up_after_s
            self._calm_since_s = now_s

    def _fitting_level(self, now_s: float) -> int:
        """The best level below the current one whose bit rate fits 80 % of the measured throughput."""
        rate = self.throughput_bps(now_s)
        size0 = self._size0_estimate()
        for k in range(self.level + 1, len(LEVELS)):
            need = size0 * LEVELS[k].size_ratio * LEVELS[k].max_fps
            if need <= 0.8 * rate:
                return k
        return len(LEVELS) - 1

    def _size0_estimate(self) -> float:
        if not self._acked:
            return 18000.0
        mean = self._acked_bytes / len(self._acked)
        return mean / LEVELS[self.level].size_ratio

    def _set(self, level: int, now_s: float) -> None:
        if level != self.level:
            self.level = level
            self._changed_s = now_s
            self.steps.append((now_s, level))
            if len(self.steps) > 100:
                del self.steps[:50]
