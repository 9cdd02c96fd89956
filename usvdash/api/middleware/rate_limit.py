"""429 for routes that need no credential, once a client or all clients together send too many.

``/api/login`` is its own kind (``api.limits.login``); ``/api/health``, ``/api/logout``,
``/openapi.json``, the page and its static files, and any unknown path share ``open_route``. Routes
that need a token or a session are left to the credential throttle and the route itself. The key
is the peer address as uvicorn reports it (proxy headers only from ``api.trusted_proxies``).
"""

from __future__ import annotations

import json
import math

from starlette.types import ASGIApp, Receive, Scope, Send

from usvdash.api.rate_limit import rate_limits

OPEN_API_PATHS = frozenset({"/api/health", "/api/logout"})


def route_kind(path: str) -> str | None:
    """The limit ``path`` counts under; None for routes that need a credential."""
    if path == "/api/login":
        return "login"
    if path in OPEN_API_PATHS:
        return "open_route"
    if path.startswith(("/api/", "/viz/")):
        return None
    return "open_route"


class RateLimitMiddleware:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = route_kind(scope["path"]) if scope["type"] == "http" else None
        if kind is None:
            await self.app(scope, receive, send)
            return
        client = scope.get("client")
        refusal = rate_limits(scope["app"]).check(kind, client[0] if client else "?")
        if refusal is None:
            await self.app(scope, receive, send)
            return
        body = json.dumps({"detail": str(refusal)}).encode()
        await send({"type": "http.response.start", "status": 429,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode()),
                                (b"retry-after", str(max(1, math.ceil(refusal.retry_after_s))).encode())]})
        await send({"type": "http.response.body", "body": body})
