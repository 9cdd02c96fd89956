"""The client's clock on this machine's monotonic clock, per control socket, from its messages' ``t_ms``.

A heartbeat or manual command may carry ``t_ms``, the client's own monotonic time when it sent
the message (the page's ``performance.now()``, a program's ``time.monotonic() * 1000``). The
offset between the two clocks is estimated as the smallest ``arrival - t_ms`` seen on the link
(the least-delayed message, as NTP's minimum filter does), allowed to grow by ``DRIFT`` seconds
per second so that a client clock running slow is followed. A message that waited in a buffer
(the server frozen, a slow link) arrives with a larger ``arrival - t_ms``, so its send time,
``t_ms + offset``, lies in the past: the supervisor counts the heartbeat as of then, and a
frozen operator link is a stale one (issue 27).

A message that arrives more than ``stall_s`` after it was sent shows that the link (or this
server) stalled; from then on every message sent before that arrival is a backlog and counts for
nothing (``sent_s`` returns None): after a freeze, only heartbeats sent after the server came back
count, so the boat stays at zero thrust until the operator's page is heard afresh.

A client clock that jumps backwards only makes its messages look older (safe); one that jumps
forwards is taken as the new reference from then on.
"""

from __future__ import annotations

import math

DRIFT = 1e-3
"""s/s: how fast the offset may grow (crystal clocks drift by < 1e-4; a 2 s freeze costs 2 ms)."""


class LinkClock:
    """Maps one link's ``t_ms`` onto the server's monotonic clock (seconds).

    Args:
        stall_s: a message this much older than its arrival marks a stall (the supervisor's
            ``heartbeat_timeout_s``: such a link would have gone stale anyway).
    """

    def __init__(self, stall_s: float) -> None:
        self.stall_s = stall_s
        self._offset_s: float | None = None
        self._arrival_s = 0.0
        self._resumed_s: float | None = None

    def sent_s(self, t_ms: float, arrival_s: float) -> float | None:
        """When a message stamped ``t_ms`` by the client was sent, on the server's clock (never
        later than ``arrival_s``); None for a message of a backlog (module docstring)."""
        if not math.isfinite(t_ms):
            raise ValueError(f"t_ms must be a finite number of milliseconds, got {t_ms!r}")
        sample = arrival_s - t_ms / 1000.0
        if self._offset_s is None:
            offset = sample
        else:
            offset = min(sample, self._offset_s + DRIFT * max(0.0, arrival_s - self._arrival_s))
        self._offset_s, self._arrival_s = offset, arrival_s
        sent = min(arrival_s, t_ms / 1000.0 + offset)
        if arrival_s - sent > self.stall_s:
            self._resumed_s = arrival_s
        if self._resumed_s is not None and sent < self._resumed_s:
            return None
        return sent
