"""Who holds control: the lease, the holder's heartbeat and its open control links.

Not locked on its own: the ``Supervisor`` facade calls it under its lock and passes the time in,
so these rules are plain state changes that tests drive without a clock.
"""

from __future__ import annotations

from usvdash.control.supervisor.errors import SupervisorError


def _check_client(client_id: object) -> str:
    if not isinstance(client_id, str) or not client_id:
        raise ValueError(f"client_id must be a non-empty string, got {client_id!r}")
    return client_id


class Lease:
    """One operator holds the control lease; taking it from another is explicit.

    Only the holder's heartbeats count. Control links (WebSockets) are counted per client, so
    "the holder's link is open" is known even when one operator has two tabs open.
    """

    def __init__(self) -> None:
        self._holder: str | None = None
        self._last_heartbeat_s: float | None = None
        self._links: dict[str, int] = {}

    @property
    def holder(self) -> str | None:
        return self._holder

    def acquire(self, client_id: str, *, take_over: bool, now_s: float) -> str | None:
        """Take the lease; acquiring counts as a heartbeat (the request shows the operator is
        there).

        Returns:
            The operator it was taken from, or None.

        Raises:
            SupervisorError: ``lease_held`` when another operator holds it and ``take_over``
                is not set.
        """
        _check_client(client_id)
        previous = self._holder if self._holder not in (None, client_id) else None
        if previous is not None and take_over is not True:
            raise SupervisorError(
                f"the control lease is held by '{previous}'; send take_over to take it",
                "lease_held",
            )
        self._holder = client_id
        self._last_heartbeat_s = now_s
        return previous

    def release(self, client_id: str) -> bool:
        """Give the lease back; a client that does not hold it changes nothing (False)."""
        if self._holder is None or self._holder != client_id:
            return False
        self.drop()
        return True

    def drop(self) -> str | None:
        """Release the lease whoever holds it (the disarm timeout); returns who held it."""
        holder, self._holder, self._last_heartbeat_s = self._holder, None, None
        return holder

    def heartbeat(self, client_id: str, now_s: float) -> bool:
        """A sign of life sent at ``now_s``; only the holder's count, and one older than the last
        never moves the link's age back. Returns whether it counted."""
        if self._holder is None or client_id != self._holder:
            return False
        if self._last_heartbeat_s is None or now_s > self._last_heartbeat_s:
            self._last_heartbeat_s = now_s
        return True

    def link_age_s(self, now_s: float) -> float | None:
        """Seconds since the holder's last heartbeat; None with no holder."""
        if self._holder is None or self._last_heartbeat_s is None:
            return None
        return max(0.0, now_s - self._last_heartbeat_s)

    # ------------------------------------------------------------------ control links
    def link_opened(self, client_id: str) -> int:
        """Count one more open control link of ``client_id``; returns its count."""
        _check_client(client_id)
        n = self._links.get(client_id, 0) + 1
        self._links[client_id] = n
        return n

    def link_closed(self, client_id: str) -> int:
        """Count one link less (never below zero); returns how many are still open."""
        n = self._links.get(client_id, 0) - 1
        if n <= 0:
            self._links.pop(client_id, None)
            return 0
        self._links[client_id] = n
        return n

    def links(self, client_id: str) -> int:
        return self._links.get(client_id, 0)

    @property
    def holder_link_open(self) -> bool:
        """Whether the holder has at least one control link open (False with no holder)."""
        return self._holder is not None and self._links.get(self._holder, 0) > 0

    def require(self, client_id: str, action: str) -> None:
        """Refuse ``action`` unless ``client_id`` holds the lease.

        Raises:
            SupervisorError: ``no_lease``, one sentence naming the client and the holder.
        """
        if self._holder is None or client_id != self._holder:
            holder = f"'{self._holder}' holds it" if self._holder else "nobody holds it"
            raise SupervisorError(
                f"cannot {action}: client '{client_id}' does not hold the control lease ({holder})",
                "no_lease",
            )
