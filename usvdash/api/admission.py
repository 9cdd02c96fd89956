"""The WebSocket handshake check shared by every socket: Origin, credentials, role, before accept().

Closing before accept() refuses the handshake (the client sees HTTP 403). The Host header was
already checked by ``HostCheckMiddleware``.
"""

from __future__ import annotations

from fastapi import WebSocket

from usvdash.api.auth import Principal, Throttled, origin_allowed


async def admit(ws: WebSocket, *, operator: bool = False, accept: bool = True,
                subprotocol: str | None = None) -> Principal | None:
    """The caller, with the handshake accepted (unless ``accept=False``); None means refused."""
    app = ws.app
    if not origin_allowed(ws, app.state.settings.api.allowed_origins):
        await ws.close(code=4003, reason="origin not allowed")
        return None
    try:
        principal = app.state.auth.authenticate(ws)
    except Throttled:
        await ws.close(code=4429, reason="too many wrong tokens; wait a minute")
        return None
    if principal is None:
        await ws.close(code=4401, reason="not logged in")
        return None
    if operator and not principal.is_operator:
        await ws.close(code=4403, reason="operator role needed")
        return None
    if accept:
        await ws.accept(subprotocol=subprotocol)
    return principal
