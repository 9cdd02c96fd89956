"""What every socket shares: the handshake check (Origin, credentials, role, before accept();
then the handshake rate and the socket caps, ``api.limits``) and the rules for incoming messages
(JSON text only, size-capped, rate-limited per kind).

Closing before accept() refuses the handshake (the client sees HTTP 403). The Host header was
already checked by ``HostCheckMiddleware``.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Coroutine
from typing import Any

from fastapi import WebSocket

from usvdash.api.auth import Principal, Throttled, origin_allowed
from usvdash.api.rate_limit import rate_limits

CLOSE_POLICY = 1008
CLOSE_TRY_LATER = 1013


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
    refusal = rate_limits(app).check("handshake", principal.client_id)
    if accept or refusal is not None:  # accepted first, so that the reason reaches the client
        await ws.accept(subprotocol=subprotocol)
    if refusal is not None:
        await ws.close(code=CLOSE_TRY_LATER, reason=str(refusal)[:120])
        return None
    return principal


async def message_allowed(ws: WebSocket, client_id: str, kind: str) -> bool:
    """Count one ``kind`` message of ``client_id`` (``api.limits.socket_message``); over the limit
    the socket is closed (1008 over the client's own rate, 1013 over everyone's) and False returned.
    Every message also refreshes the session's idle timer (at most once a second per client)."""
    app = ws.app
    app.state.auth.sessions.touch(client_id)
    refusal = rate_limits(app).check(kind, client_id)
    if refusal is None:
        return True
    code = CLOSE_POLICY if refusal.scope == "client" else CLOSE_TRY_LATER
    await ws.close(code=code, reason=str(refusal)[:120])
    return False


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


MAX_IDLE_MESSAGE_BYTES = 256


async def read_messages(ws: WebSocket, client_id: str, *, where: str) -> None:
    """The reader of a socket that expects no messages (telemetry, video without acks): text is
    counted (kind ``other``) and dropped, a binary frame closes it with 1003; returns once closed."""
    while True:
        text = await receive_text(ws, max_bytes=MAX_IDLE_MESSAGE_BYTES, where=where)
        if text is None or not await message_allowed(ws, client_id, "other"):
            return


async def first_of(*work: Coroutine[Any, Any, None]) -> None:
    """Run ``work`` together until the first one ends; cancel the rest; re-raise its error."""
    tasks = [asyncio.ensure_future(w) for w in work]
    try:
        done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for task in done:
            task.result()
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(BaseException):
                await task
