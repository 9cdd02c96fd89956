"""Tokens, roles, sessions and the WebSocket origin check.

Programs send ``Authorization: Bearer <token>`` (sockets may use ``?token=``); the page trades a
token for an HttpOnly session cookie at log-in. Every token check, on every path, goes through
one ``CredentialThrottle`` (usvdash/api/throttle.py). A client's identity (``client_id``) is what
the control lease is held by.

Device ids (the throttle's key for a browser that logged in before) cannot be minted for free:
one is given only at a successful log-in, at most ``new_devices_per_address`` new ones per client
address per ``new_devices_window_s`` (``api.limits``), never by evicting another (the table only
loses ids that expire), and a device that reaches the wrong-token limit loses its id for good.
So holding a viewer token buys at most that many extra allowances, and a flood of log-ins
cannot push an operator's browser out.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
import time
from collections import OrderedDict, deque

from starlette.requests import HTTPConnection

from usvdash.api.origins import origin_ok
from usvdash.api.principal import Principal, Role
from usvdash.api.sessions import SessionStore
from usvdash.api.throttle import CredentialThrottle, Throttled

__all__ = [
    "DEVICE_COOKIE",
    "SESSION_COOKIE",
    "Authenticator",
    "Principal",
    "Role",
    "Throttled",
    "origin_allowed",
]

SESSION_COOKIE = "usvdash_session"
DEVICE_COOKIE = "usvdash_device"
DEVICE_LIFETIME_S = 30 * 86400.0
MAX_DEVICES = 1000
NEW_DEVICES_PER_ADDRESS = 5
NEW_DEVICES_WINDOW_S = 3600.0


class Authenticator:
    """Holds the tokens, the live sessions and the throttle (in memory: a restart logs everyone out)."""

    def __init__(self, operator_tokens: list[str], viewer_tokens: list[str]) -> None:
        if not operator_tokens and not viewer_tokens:
            raise ValueError("at least one token is needed")
        self._tokens: dict[str, Role] = {t: "viewer" for t in viewer_tokens}
        self._tokens.update({t: "operator" for t in operator_tokens})
        self.sessions = SessionStore()
        self.throttle = CredentialThrottle()
        self._devices: OrderedDict[str, float] = OrderedDict()  # device id -> expiry (monotonic)
        self._devices_lock = threading.Lock()
        self._mints: dict[str, deque[float]] = {}  # address -> when its device ids were minted
        self.new_devices_per_address = NEW_DEVICES_PER_ADDRESS
        self.new_devices_window_s = NEW_DEVICES_WINDOW_S

    def configure(self, *, session_idle_s: float, session_max_s: float, max_sessions: int,
                  max_failures: int, window_s: float, new_devices_per_address: int | None = None,
                  new_devices_window_s: float | None = None) -> None:
        """Apply the ``api.session_*``, ``api.auth_*`` and ``api.limits.new_devices_*`` settings
        (called by the app factory)."""
        self.sessions.idle_s, self.sessions.max_s = session_idle_s, session_max_s
        self.sessions.max_sessions = max_sessions
        self.throttle.max_failures, self.throttle.window_s = max_failures, window_s
        if new_devices_per_address is not None:
            self.new_devices_per_address = new_devices_per_address
        if new_devices_window_s is not None:
            self.new_devices_window_s = new_devices_window_s

    @classmethod
    def generated(cls) -> tuple[Authenticator, str, str]:
        """Fresh random tokens, one per role, for a server started without any."""
        operator, viewer = secrets.token_urlsafe(18), secrets.token_urlsafe(18)
        return cls([operator], [viewer]), operator, viewer

    # ------------------------------------------------------------------ tokens
    def role_of_token(self, token: str) -> Role | None:
        found: Role | None = None
        for known, role in self._tokens.items():  # compare against all: no early exit
            if hmac.compare_digest(known.encode(), token.encode()):
                found = role
        return found

    def throttle_key(self, conn: HTTPConnection) -> str:
        device = conn.cookies.get(DEVICE_COOKIE)
        if device and self._devices.get(device, 0.0) > time.monotonic():
            return f"device:{device}"
        return f"addr:{conn.client.host if conn.client else '?'}"

    def _checked_role(self, conn: HTTPConnection, token: str) -> Role | None:
        key = self.throttle_key(conn)
        self.throttle.check(key)  # raises Throttled before the token is looked at
        role = self.role_of_token(token)
        if role is None:
            self.throttle.failed(key)
            if key.startswith("device:") and self.throttle.over(key):
                with self._devices_lock:  # a guessing device loses its own allowance for good
                    self._devices.pop(key.removeprefix("device:"), None)
        return role

    # ------------------------------------------------------------------ sessions
    def login(self, conn: HTTPConnection, token: str,
              name: str | None = None) -> tuple[str, Principal, str | None] | None:
        """``(session id, principal, device id or None)`` for a right token, None for a wrong one.
        ``name`` is the display name others see while this session holds control.

        Raises:
            Throttled: this client has sent too many wrong tokens lately.
            NameTaken: another live session uses ``name`` (usvdash/api/sessions.py).
        """
        role = self._checked_role(conn, token)
        if role is None:
            return None
        session_id, principal = self.sessions.create(role, name, conn.cookies.get(DEVICE_COOKIE))
        device = self._device_for(conn)
        self.sessions.set_device(session_id, device)
        return session_id, principal, device

    def _device_for(self, conn: HTTPConnection) -> str | None:
        """The caller's device id, renewed; a new one only within its address's minting budget
        (``new_devices_per_address`` per ``new_devices_window_s``) and while the table has room.
        None: none could be given (the caller stays keyed by its address)."""
        device = conn.cookies.get(DEVICE_COOKIE)
        now = time.monotonic()
        with self._devices_lock:
            if device and self._devices.get(device, 0.0) > now:
                self._devices[device] = now + DEVICE_LIFETIME_S
                self._devices.move_to_end(device)
                return device
            address = conn.client.host if conn.client else "?"
            minted = self._mints.setdefault(address, deque())
            while minted and now - minted[0] >= self.new_devices_window_s:
                minted.popleft()
            if len(minted) >= self.new_devices_per_address or len(self._devices) >= MAX_DEVICES:
                return None  # never evict: a flood of log-ins cannot push out a known browser
            minted.append(now)
            device = secrets.token_urlsafe(18)
            self._devices[device] = now + DEVICE_LIFETIME_S
            return device

    def display_name(self, client_id: str | None) -> str | None:
        """A person-readable name for ``client_id``: the log-in name, else the role and a short id."""
        if client_id is None:
            return None
        principal = self.sessions.find(client_id)
        kind, _, short = client_id.partition(":")
        if principal is not None:
            return principal.name or f"unnamed {principal.role} ({short[:4]})"
        return f"{'program' if kind == 'token' else 'operator'} ({short[:4]})"

    def logout(self, session_id: str) -> Principal | None:
        """End the session; returns whose it was (to close its sockets and release its lease)."""
        return self.sessions.end(session_id)

    def authenticate(self, conn: HTTPConnection) -> Principal | None:
        """The caller of an HTTP request or WebSocket handshake, or None.

        Raises:
            Throttled: a token was sent by a client over the wrong-token limit.
        """
        header = conn.headers.get("authorization", "")
        token = header[7:].strip() if header.lower().startswith("bearer ") else None
        if token is None and conn.scope["type"] == "websocket":
            token = conn.query_params.get("token")
        if token:
            role = self._checked_role(conn, token)
            if role is None:
                return None
            digest = hashlib.sha256(token.encode()).hexdigest()[:12]
            return Principal(role, f"token:{digest}")
        session_id = conn.cookies.get(SESSION_COOKIE)
        return self.sessions.get(session_id) if session_id else None

    def expire(self) -> list[Principal]:
        """Drop expired sessions and devices; the principals whose sessions ended since last time."""
        now = time.monotonic()
        with self._devices_lock:
            for device, until in list(self._devices.items()):
                if until <= now:
                    del self._devices[device]
            for address, minted in list(self._mints.items()):
                if not minted or now - minted[-1] >= self.new_devices_window_s:
                    del self._mints[address]
        self.throttle.prune()
        return self.sessions.expire()


def origin_allowed(conn: HTTPConnection, extra_origins: list[str]) -> bool:
    """A browser's WebSocket must come from this server's own page (or a configured origin).

    Scheme, host and port must all match. Non-browser clients send no Origin header; they still
    need a token.
    """
    return origin_ok(conn.scope, extra_origins)[0]
