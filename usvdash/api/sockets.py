"""WebSocket endpoints: video (binary, newest frame only), telemetry (JSON), operator control.

Every socket is authenticated and its Origin checked BEFORE accept(): Starlette's CORS middleware
does not cover WebSockets. Closing before accept refuses the handshake (the client sees HTTP 403).
"""

from __future__ import annotations

import asyncio
import json
import time
from typing import Annotated

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import Field, TypeAdapter, ValidationError

from usvdash.api.auth import Principal, origin_allowed
from usvdash.api.schemas import EstopMessage, HeartbeatMessage, ManualMessage
from usvdash.control.supervisor import SupervisorError

router = APIRouter()

TELEMETRY_INTERVAL_S = 0.05  # 20 Hz to the plots
# Discriminated by "type", so an error names the field of the message that was meant.
_control_message = TypeAdapter(
    Annotated[HeartbeatMessage | ManualMessage | EstopMessage, Field(discriminator="type")]
)


async def _admit(ws: WebSocket, *, operator: bool = False) -> Principal | None:
    """Authenticate + origin check before the handshake completes; None means refused."""
    app = ws.app
    if not origin_allowed(ws, app.state.settings.api.allowed_origins):
        await ws.close(code=4003, reason="origin not allowed")
        return None
    principal = app.state.auth.authenticate(ws)
    if principal is None:
        await ws.close(code=4401, reason="not logged in")
        return None
    if operator and not principal.is_operator:
        await ws.close(code=4403, reason="operator role needed")
        return None
    await ws.accept()
    return principal


@router.websocket("/ws/video")
async def video(ws: WebSocket) -> None:
    if await _admit(ws) is None:
        return
    bus = ws.app.state.loop.bus
    try:
        async for message in bus.stream("video"):
            await ws.send_bytes(message)
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        pass


@router.websocket("/ws/telemetry")
async def telemetry(ws: WebSocket) -> None:
    principal = await _admit(ws)
    if principal is None:
        return
    loop = ws.app.state.loop
    try:
        async for sample in loop.bus.stream("telemetry", min_interval_s=TELEMETRY_INTERVAL_S):
            status = loop.status()
            status["role"] = principal.role
            status["you_hold_lease"] = status["lease_holder"] == principal.client_id
            await ws.send_text(json.dumps({**sample, "status": status}))
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        pass


class _RateLimiter:
    """Token bucket: ``rate_per_s`` sustained, bursts up to one second's worth."""

    def __init__(self, rate_per_s: float) -> None:
        self.rate, self.tokens, self.last = rate_per_s, rate_per_s, time.monotonic()

    def allow(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.rate, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@router.websocket("/ws/control")
async def control(ws: WebSocket) -> None:
    principal = await _admit(ws, operator=True)
    if principal is None:
        return
    api = ws.app.state.settings.api
    loop = ws.app.state.loop
    limiter = _RateLimiter(api.max_messages_per_s)
    client = principal.client_id
    loop.control_link_opened(client)
    try:
        while True:
            text = await ws.receive_text()
            if len(text.encode()) > api.max_message_bytes:
                await ws.close(code=1009, reason=f"message over {api.max_message_bytes} bytes")
                return
            if not limiter.allow():
                await ws.close(code=1008, reason=f"over {api.max_messages_per_s:g} messages per second")
                return
            reply = _handle_control(loop, client, text)
            if reply is not None:
                await ws.send_text(json.dumps(reply))
    except (WebSocketDisconnect, RuntimeError, ConnectionError, asyncio.CancelledError):
        pass
    finally:
        loop.control_link_closed(client)


def _handle_control(loop, client: str, text: str) -> dict | None:
    """Apply one operator message; returns an error reply or None. Never raises."""
    try:
        message = _control_message.validate_json(text)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "message"
        return {"type": "error", "detail": f"{field}: {err['msg']}"}
    try:
        if isinstance(message, EstopMessage):
            loop.estop(client)
        elif isinstance(message, ManualMessage):
            loop.manual(client, message.surge, message.yaw)
        else:
            loop.heartbeat(client)
    except (SupervisorError, ValueError) as exc:
        return {"type": "error", "detail": str(exc)}
    return None
