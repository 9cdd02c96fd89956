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


class PeriodMeter:
    """The control loop's own period and frame age over the last ``window_s`` seconds of wall time:
    what the loop reports of itself (``Status.loop_period``), whatever loads its host."""

    def __init__(self, window_s: float = 2.0) -> None:
        self._window_s = window_s
        self._samples: deque[tuple[float, float, float | None]] = deque()
        self._last: float | None = None
        self._lock = threading.Lock()

    def tick(self, now: float, frame_age_s: float | None) -> None:
        """A period starts at ``now`` (monotonic wall seconds) with a frame ``frame_age_s`` old."""
        with self._lock:
            if self._last is not None:
                self._samples.append((now, now - self._last, frame_age_s))
            self._last = now
            while self._samples and now - self._samples[0][0] > self._window_s:
                self._samples.popleft()

    def summary(self) -> dict[str, float | int | None] | None:
        """Median and worst period and frame age (ms) over the window; None before two periods."""
        with self._lock:
            samples = list(self._samples)
        if not samples:
            return None
        periods = sorted(p for _, p, _ in samples)
        ages = sorted(a for _, _, a in samples if a is not None)
        return {"window_s": self._window_s, "periods": len(periods),
                "median_ms": round(1000 * periods[len(periods) // 2], 3), "worst_ms": round(1000 * periods[-1], 3),
                "frame_age_median_ms": round(1000 * ages[len(ages) // 2], 3) if ages else None,
                "frame_age_worst_ms": round(1000 * ages[-1], 3) if ages else None}
