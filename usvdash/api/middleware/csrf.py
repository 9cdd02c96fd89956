"""Cross-site request forgery: a state-changing request must come from this server's own page.

POST, PUT, PATCH and DELETE pass when their ``Origin`` is this server's origin (scheme, host and
port all equal) or one of ``api.allowed_origins``. A request without ``Origin`` passes when it
carries the custom header ``X-Usvdash-Request`` (a cross-site form cannot set one) or when it
carries no session cookie (a program with a Bearer token: a browser never adds that by itself).
Anything else gets 403 before the route runs. SameSite alone does not separate two ports on
localhost, so it is not relied on.
"""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Receive, Scope, Send

from usvdash.api.auth import SESSION_COOKIE
from usvdash.api.origins import origin_ok

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
CUSTOM_HEADER = b"x-usvdash-request"


def _has_session_cookie(scope: Scope) -> bool:
    cookie_name = SESSION_COOKIE.encode() + b"="
    return any(k == b"cookie" and cookie_name in v for k, v in scope["headers"])


class CsrfMiddleware:
    def __init__(self, app: ASGIApp, extra_origins: list[str]) -> None:
        self.app, self.extra_origins = app, list(extra_origins)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] in SAFE_METHODS:
            await self.app(scope, receive, send)
            return
        allowed, origin = origin_ok(scope, self.extra_origins)
        if origin is None:
            has_custom = any(k == CUSTOM_HEADER for k, _ in scope["headers"])
            allowed = has_custom or not _has_session_cookie(scope)
            detail = ("cookie-authenticated request without Origin: send the page's Origin or the "
                      "'X-Usvdash-Request' header")
        else:
            detail = f"Origin '{origin[:80]}' is not this server's page (api.allowed_origins)"
        if allowed:
            await self.app(scope, receive, send)
            return
        body = json.dumps({"detail": detail}).encode()
        await send({"type": "http.response.start", "status": 403,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
