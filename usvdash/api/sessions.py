"""Page sessions: random ids with an idle and an absolute lifetime, in a bounded table.

A session ends when unused (no request, no message on its sockets) for ``idle_s``, ``max_s``
after log-in, at log-out, or when the table is full and it is the least recently used. Ended
sessions are reported by ``expire()`` so that their sockets can be closed and their control
lease released. Thread-safe: routes run in a thread pool while the sweeper runs on the event loop.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from usvdash.api.names import fold
from usvdash.api.principal import Principal, Role

TOUCH_EVERY_S = 1.0


class NameTaken(ValueError):
    """A display name another live session uses (the API answers 422)."""


@dataclass
class _Session:
    principal: Principal
    created_s: float
    used_s: float
    device: str | None = None  # the browser's device id at log-in (a reload may keep its name)


class SessionStore:
    def __init__(self, idle_s: float = 1800.0, max_s: float = 43200.0, max_sessions: int = 1000,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.idle_s, self.max_s, self.max_sessions = idle_s, max_s, max_sessions
        self._clock = clock
        self._sessions: OrderedDict[str, _Session] = OrderedDict()  # least recently used first
        self._ended: list[Principal] = []
        self._touched: dict[str, float] = {}  # client id -> last touch()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._sessions)

    def create(self, role: Role, name: str | None = None, device: str | None = None) -> tuple[str, Principal]:
        """A new session; ``name`` must not be another live session's once folded (``names.fold``)
        unless that session was opened by the same ``device``.

        Raises:
            NameTaken: the name is in use.
        """
        session_id = secrets.token_urlsafe(24)
        principal = Principal(role, f"session:{secrets.token_hex(6)}", name)
        now = self._clock()
        with self._lock:
            if name is not None:
                folded = fold(name)
                for other in self._sessions.values():
                    if other.principal.name is not None and fold(other.principal.name) == folded \
                            and (device is None or other.device != device) and not self._expired(other, now):
                        raise NameTaken(f"name: '{name}' is in use by another session; choose another")
            self._sessions[session_id] = _Session(principal, now, now, device)
            while len(self._sessions) > self.max_sessions:
                _, evicted = self._sessions.popitem(last=False)
                self._ended.append(evicted.principal)
        return session_id, principal

    def get(self, session_id: str) -> Principal | None:
        """The session's principal (and mark it used), or None if unknown or expired."""
        now = self._clock()
        with self._lock:
            session = self._sessions.get(session_id)
            if session is None:
                return None
            if self._expired(session, now):
                del self._sessions[session_id]
                self._ended.append(session.principal)
                return None
            session.used_s = now
            self._sessions.move_to_end(session_id)
            return session.principal

    def set_device(self, session_id: str, device: str | None) -> None:
        """Record the device id the session's browser was given at log-in."""
        with self._lock:
            session = self._sessions.get(session_id)
            if session is not None:
                session.device = device

    def touch(self, client_id: str) -> bool:
        """Mark the live session of ``client_id`` used (its sockets' traffic); at most once per
        ``TOUCH_EVERY_S`` per client, so a socket's messages cost a dict lookup. Returns whether
        a session was marked."""
        now = self._clock()
        with self._lock:
            if now - self._touched.get(client_id, -TOUCH_EVERY_S) < TOUCH_EVERY_S:
                return False
            self._touched[client_id] = now
            if len(self._touched) > 2 * self.max_sessions:
                self._touched.clear()
            for session_id, session in self._sessions.items():
                if session.principal.client_id == client_id and not self._expired(session, now):
                    session.used_s = now
                    self._sessions.move_to_end(session_id)
                    return True
        return False

    def end(self, session_id: str) -> Principal | None:
        with self._lock:
            session = self._sessions.pop(session_id, None)
        return None if session is None else session.principal

    def find(self, client_id: str) -> Principal | None:
        """The live session's principal with this client id, or None."""
        with self._lock:
            return next((s.principal for s in self._sessions.values() if s.principal.client_id == client_id),
                        None)

    def expire(self) -> list[Principal]:
        """Remove expired sessions; return every principal ended since the last call."""
        now = self._clock()
        with self._lock:
            for session_id, session in list(self._sessions.items()):
                if self._expired(session, now):
                    del self._sessions[session_id]
                    self._ended.append(session.principal)
            ended, self._ended = self._ended, []
        return ended

    def _expired(self, session: _Session, now: float) -> bool:
        return now - session.used_s >= self.idle_s or now - session.created_s >= self.max_s
