"""One throttle for every credential path: log-in, ``Authorization: Bearer`` and ``?token=``.

Wrong tokens are counted per client key in a sliding window; a key over ``max_failures`` gets
429 for ANY token (right or wrong) until the window has passed, so a guesser learns nothing
while blocked. The key is the peer address (proxy headers only from ``api.trusted_proxies``),
or, for a browser that has logged in before, its device id (``usvdash_device`` cookie, set at
a successful log-in, within a budget per address: usvdash/api/auth.py). So someone else's
guesses from the same address (every local process shares 127.0.0.1) do not lock out an
operator's browser; a program on that address waits out the window. The table is bounded:
expired keys are dropped, and the oldest go first when full.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable


class Throttled(Exception):
    """Too many wrong tokens from this client key; ``retry_after_s`` until the next try counts."""

    def __init__(self, retry_after_s: float) -> None:
        super().__init__(f"token: too many wrong tokens from this client; retry in {retry_after_s:.0f} s")
        self.retry_after_s = retry_after_s


class CredentialThrottle:
    def __init__(self, max_failures: int = 10, window_s: float = 60.0, max_keys: int = 10000,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.max_failures, self.window_s, self.max_keys = max_failures, window_s, max_keys
        self._clock = clock
        self._failures: OrderedDict[str, deque[float]] = OrderedDict()
        self._lock = threading.Lock()  # routes run in a thread pool

    def __len__(self) -> int:
        return len(self._failures)

    def check(self, key: str) -> None:
        """Raise ``Throttled`` when ``key`` is over the limit (before its token is even looked at)."""
        now = self._clock()
        with self._lock:
            recent = self._recent(key, now)
            if recent is not None and len(recent) >= self.max_failures:
                raise Throttled(max(recent[0] + self.window_s - now, 0.0))

    def over(self, key: str) -> bool:
        """Whether ``key`` is at the limit now (its next try would get ``Throttled``)."""
        with self._lock:
            recent = self._recent(key, self._clock())
            return recent is not None and len(recent) >= self.max_failures

    def failed(self, key: str) -> None:
        now = self._clock()
        with self._lock:
            recent = self._recent(key, now)
            if recent is None:
                recent = self._failures[key] = deque()
            recent.append(now)
            if len(recent) > self.max_failures:
                recent.popleft()
            self._failures.move_to_end(key)
            self._prune(now)

    def prune(self, now: float | None = None) -> None:
        """Drop keys with no failure inside the window; then the oldest while over ``max_keys``."""
        with self._lock:
            self._prune(self._clock() if now is None else now)

    def _prune(self, now: float) -> None:
        while self._failures:
            times = next(iter(self._failures.values()))
            if len(self._failures) > self.max_keys or not times or now - times[-1] >= self.window_s:
                self._failures.popitem(last=False)
            else:
                break

    def _recent(self, key: str, now: float) -> deque[float] | None:
        times = self._failures.get(key)
        if times is None:
            return None
        while times and now - times[0] >= self.window_s:
            times.popleft()
        return times
