"""Token buckets per client and for everyone together, one pair per kind of request or message.

A kind (``open_route``, ``login``, ``heartbeat``, ``manual``, ``ack``, ...) has a bucket per client
key (the peer address for routes without a credential, the client id on sockets) and one shared
by all clients, so neither one client nor many together can make the web server busy enough to
slow the control loop (issue 27). A bucket holds ``burst`` tokens and refills at ``per_s``; a
request that finds it empty is refused (429 on HTTP, a close code on sockets) and told how long
until a token is back. The per-client table is bounded: the least recently used keys go first,
and a key that went is simply a full bucket again (the bound keeps memory flat under a flood of
addresses; the shared bucket still holds).

The e-stop is never counted: stopping is never refused.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from usvdash.config import LimitSettings, RateSettings

MAX_KEYS = 10000


@dataclass
class TokenBucket:
    """``burst`` tokens at most, ``per_s`` more each second; ``take`` spends one."""

    per_s: float
    burst: float
    tokens: float
    stamp_s: float

    @classmethod
    def full(cls, rate: RateSettings, now_s: float) -> TokenBucket:
        return cls(rate.per_s, rate.burst, rate.burst, now_s)

    def take(self, now_s: float) -> float:
        """Spend a token: 0.0 when there was one, else the seconds until there is one (none spent)."""
        self.tokens = min(self.burst, self.tokens + max(0.0, now_s - self.stamp_s) * self.per_s)
        self.stamp_s = now_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return 0.0
        return (1.0 - self.tokens) / self.per_s


@dataclass(frozen=True)
class Refusal:
    """Why a request was refused: whose bucket ran dry and when to try again."""

    kind: str
    scope: str  # "client" or "total"
    per_s: float
    retry_after_s: float

    def __str__(self) -> str:
        who = "from this client" if self.scope == "client" else "from all clients together"
        return (f"rate limit: over {self.per_s:g} {self.kind} requests per second {who} "
                f"(api.limits); retry in {max(self.retry_after_s, 0.001):.3f} s")


class RateLimits:
    """The buckets of every kind; thread-safe (routes run in a thread pool, sockets on the loop)."""

    def __init__(self, settings: LimitSettings, *, clock: Callable[[], float] = time.monotonic,
                 max_keys: int = MAX_KEYS) -> None:
        self.settings = settings
        self._clock = clock
        self._max_keys = max_keys
        self._clients: OrderedDict[tuple[str, str], TokenBucket] = OrderedDict()
        self._totals: dict[str, TokenBucket] = {}
        self._lock = threading.Lock()

    def check(self, kind: str, key: str) -> Refusal | None:
        """Count one ``kind`` request from client ``key``; None when allowed, else the refusal.

        A refusal by the shared bucket spends nothing of the client's; one by the client's own
        spends nothing of the shared one, so a flooding client does not use up everyone's share.
        """
        per_client, total = self.settings.rates(kind)
        now = self._clock()
        with self._lock:
            mine = self._clients.get((kind, key))
            if mine is None:
                mine = self._clients[(kind, key)] = TokenBucket.full(per_client, now)
                while len(self._clients) > self._max_keys:
                    self._clients.popitem(last=False)
            else:
                self._clients.move_to_end((kind, key))
            wait = mine.take(now)
            if wait > 0.0:
                return Refusal(kind, "client", per_client.per_s, wait)
            shared = self._totals.get(kind)
            if shared is None:
                shared = self._totals[kind] = TokenBucket.full(total, now)
            wait = shared.take(now)
            if wait > 0.0:
                mine.tokens = min(mine.burst, mine.tokens + 1.0)  # give the client's token back
                return Refusal(kind, "total", total.per_s, wait)
            return None

    def __len__(self) -> int:
        return len(self._clients)


def rate_limits(app: Any) -> RateLimits:
    """The app's buckets (made on first use from ``api.limits``; the event loop's thread only)."""
    limits = getattr(app.state, "rate_limits", None)
    if limits is None:
        limits = app.state.rate_limits = RateLimits(app.state.settings.api.limits)
    return limits
