"""Answer only to this server's own names: a foreign Host header gets 400 (HTTP) or a refused handshake.

This is what stops DNS rebinding: a page on ``evil.example`` that rebinds its name to 127.0.0.1
still sends ``Host: evil.example``.
"""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Receive, Scope, Send

from usvdash.api.origins import split_host


class HostCheckMiddleware:
    def __init__(self, app: ASGIApp, allowed: frozenset[str]) -> None:
        self.app, self.allowed = app, allowed

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        host = next((v.decode("latin-1") for k, v in scope["headers"] if k == b"host"), "")
        name, port = split_host(host)
        if name in self.allowed and port != -1:
            await self.app(scope, receive, send)
            return
        detail = (f"Host '{host[:80]}' is not a name of this server; add it to api.allowed_hosts "
                  f"(now: {', '.join(sorted(self.allowed))})")
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 4400, "reason": "host not allowed"})
            return
        body = json.dumps({"detail": detail}).encode()
        await send({"type": "http.response.start", "status": 400,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
