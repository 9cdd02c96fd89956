"""What every socket shares: the handshake check (Origin, credentials, role, before accept()) and
the rule for incoming messages (JSON text only, size-capped).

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


async def receive_text(ws: WebSocket, *, max_bytes: int, where: str) -> str | None:
    """The next text message; None once the client left or was closed for a bad message:
    a binary frame (1003) or one over ``max_bytes`` (1009)."""
    message = await ws.receive()
    if message["type"] == "websocket.disconnect":
        return None
    text = message.get("text")
    if text is None:
        await ws.close(code=1003, reason=f"binary frames are not accepted on {where}: send JSON text")
        return None
    if len(text.encode()) > max_bytes:
        await ws.close(code=1009, reason=f"message over {max_bytes} bytes")
        return None
    return str(text)
