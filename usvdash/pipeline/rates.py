"""Event rates over a sliding window (robust to jitter, unlike a mean of 1/dt)."""

from __future__ import annotations

import threading
from collections import deque


class RateMeter:
    """Events per second over the last ``window_s`` seconds of ``tick(now)`` calls."""

    def __init__(self, window_s: float = 2.0) -> None:
        self._window_s = window_s
        self._ticks: deque[float] = deque()
        self._lock = threading.Lock()

    def tick(self, now: float) -> None:
        with self._lock:
            self._ticks.append(now)
            while self._ticks and now - self._ticks[0] > self._window_s:
                self._ticks.popleft()

    @property
    def hz(self) -> float:
        with self._lock:
            if len(self._ticks) < 2 or self._ticks[-1] <= self._ticks[0]:
                return 0.0
            return (len(self._ticks) - 1) / (self._ticks[-1] - self._ticks[0])
