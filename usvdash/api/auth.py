"""Tokens, roles, sessions and the WebSocket origin check.

Programs send ``Authorization: Bearer <token>``; the page trades a token for an HttpOnly session
cookie at log-in. A client's identity (``client_id``) is what the control lease is held by.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import time
from dataclasses import dataclass
from typing import Literal
from urllib.parse import urlsplit

from starlette.requests import HTTPConnection

Role = Literal["viewer", "operator"]
SESSION_COOKIE = "usvdash_session"


@dataclass(frozen=True)
class Principal:
    """Who is calling: a role and a stable id (per session for the page, per token for programs)."""

    role: Role
    client_id: str
    name: str | None = None
    """The display name given at log-in (None for programs with a Bearer token)."""

    @property
    def is_operator(self) -> bool:
        return self.role == "operator"


class Authenticator:
    """Holds the tokens and the live sessions (in memory: a restart logs everyone out)."""

    def __init__(self, operator_tokens: list[str], viewer_tokens: list[str]) -> None:
        if not operator_tokens and not viewer_tokens:
            raise ValueError("at least one token is needed")
        self._tokens: dict[str, Role] = {t: "viewer" for t in viewer_tokens}
        self._tokens.update({t: "operator" for t in operator_tokens})
        self._sessions: dict[str, Principal] = {}

    @classmethod
    def generated(cls) -> tuple[Authenticator, str, str]:
        """Fresh random tokens, one per role, for a server started without any."""
        operator, viewer = secrets.token_urlsafe(18), secrets.token_urlsafe(18)
        return cls([operator], [viewer]), operator, viewer

    def role_of_token(self, token: str) -> Role | None:
        for known, role in self._tokens.items():
            if hmac.compare_digest(known.encode(), token.encode()):
                return role
        return None

    def login(self, token: str, name: str | None = None) -> tuple[str, Principal] | None:
        """A new session id and its principal, or None for an unknown token."""
        role = self.role_of_token(token)
        if role is None:
            return None
        session_id = secrets.token_urlsafe(24)
        principal = Principal(role, f"session:{session_id[:12]}", name)
        self._sessions[session_id] = principal
        return session_id, principal

    def display_name(self, client_id: str | None) -> str | None:
        """A person-readable name for ``client_id``: the log-in name, else the role and a short id."""
        if client_id is None:
            return None
        for principal in self._sessions.values():
            if principal.client_id == client_id:
                return principal.name or f"unnamed {principal.role} ({client_id.split(':', 1)[-1][:4]})"
        kind, _, short = client_id.partition(":")
        return f"{'program' if kind == 'token' else 'operator'} ({short[:4]})"

    def logout(self, session_id: str) -> None:
        self._sessions.pop(session_id, None)

    def authenticate(self, conn: HTTPConnection) -> Principal | None:
        """The caller of an HTTP request or WebSocket handshake, or None."""
        header = conn.headers.get("authorization", "")
        token = header[7:].strip() if header.lower().startswith("bearer ") else None
        if token is None and conn.scope["type"] == "websocket":
            token = conn.query_params.get("token")
        if token:
            role = self.role_of_token(token)
            if role is None:
                return None
            digest = hashlib.sha256(token.encode()).hexdigest()[:12]
            return Principal(role, f"token:{digest}")
        session_id = conn.cookies.get(SESSION_COOKIE)
        return self._sessions.get(session_id) if session_id else None


class LoginThrottle:
    """At most ``max_failures`` wrong tokens per client address per ``window_s`` (then 429)."""

    def __init__(self, max_failures: int = 10, window_s: float = 60.0) -> None:
        self.max_failures, self.window_s = max_failures, window_s
        self._failures: dict[str, list[float]] = {}

    def blocked(self, address: str) -> bool:
        now = time.monotonic()
        recent = [t for t in self._failures.get(address, []) if now - t < self.window_s]
        self._failures[address] = recent
        return len(recent) >= self.max_failures

    def failed(self, address: str) -> None:
        self._failures.setdefault(address, []).append(time.monotonic())


def origin_allowed(conn: HTTPConnection, extra_origins: list[str]) -> bool:
    """A browser's WebSocket must come from this server's own page (or a configured origin).

    Non-browser clients send no Origin header; they still need a token.
    """
    origin = conn.headers.get("origin")
    if origin is None:
        return True
    if origin in extra_origins:
        return True
    host = conn.headers.get("host", "")
    return urlsplit(origin).netloc == host
