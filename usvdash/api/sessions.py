"""Page sessions: random ids with an idle and an absolute lifetime, in a bounded table.

A session ends when unused for ``idle_s``, ``max_s`` after log-in, at log-out, or when the table
is full and it is the least recently used. Ended sessions are reported by ``expire()`` so that
their sockets can be closed and their control lease released. Thread-safe: routes run in a
thread pool while the sweeper runs on the event loop.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from usvdash.api.principal import Principal, Role


@dataclass
class _Session:
    principal: Principal
    created_s: float
    used_s: float


class SessionStore:
    def __init__(self, idle_s: float = 1800.0, max_s: float = 43200.0, max_sessions: int = 1000,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.idle_s, self.max_s, self.max_sessions = idle_s, max_s, max_sessions
        self._clock = clock
        self._sessions: OrderedDict[str, _Session] = OrderedDict()  # least recently used first
        self._ended: list[Principal] = []
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._sessions)

    def create(self, role: Role, name: str | None = None) -> tuple[str, Principal]:
        session_id = secrets.token_urlsafe(24)
        principal = Principal(role, f"session:{secrets.token_hex(6)}", name)
        now = self._clock()
        with self._lock:
            self._sessions[session_id] = _Session(principal, now, now)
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
