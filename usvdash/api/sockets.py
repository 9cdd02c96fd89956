"""WebSocket endpoints: video (binary, newest frame only), telemetry (JSON), operator control.

Every socket is authenticated and its Origin checked BEFORE accept() (``admission.admit``):
Starlette's CORS middleware does not cover WebSockets. Closing before accept refuses the
handshake (the client sees HTTP 403). Each open socket is registered under its client id, so
that a log-out or an expired session closes it (4401).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from typing import Annotated

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import Field, TypeAdapter, ValidationError

from usvdash.api.admission import admit, receive_text
from usvdash.api.schemas import EstopMessage, HeartbeatMessage, ManualMessage
from usvdash.api.video_socket import stream_video
from usvdash.control.supervisor import SupervisorError
from usvdash.live import LiveLoop

router = APIRouter()

TELEMETRY_INTERVAL_S = 0.05  # 20 Hz to the plots
# Discriminated by "type", so an error names the field of the message that was meant.
_control_message = TypeAdapter(
    Annotated[HeartbeatMessage | ManualMessage | EstopMessage, Field(discriminator="type")]
)
_GONE = (WebSocketDisconnect, RuntimeError, ConnectionError)


@router.websocket("/ws/video")
async def video(ws: WebSocket) -> None:
    principal = await admit(ws)
    if principal is None:
        return

    async def body() -> None:
        with contextlib.suppress(*_GONE):
            await stream_video(ws, adaptive=ws.query_params.get("ack") == "1")

    await ws.app.state.connections.run(principal.client_id, ws, body)


@router.websocket("/ws/telemetry")
async def telemetry(ws: WebSocket) -> None:
    principal = await admit(ws)
    if principal is None:
        return
    loop = ws.app.state.loop

    async def body() -> None:
        with contextlib.suppress(*_GONE):
            async for sample in loop.bus.stream("telemetry", min_interval_s=TELEMETRY_INTERVAL_S):
                status = loop.status()
                status["role"] = principal.role
                status["you_hold_lease"] = status["lease_holder"] == principal.client_id
                await ws.send_text(json.dumps({**sample, "status": status}))

    await ws.app.state.connections.run(principal.client_id, ws, body)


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
    principal = await admit(ws, operator=True)
    if principal is None:
        return
    api = ws.app.state.settings.api
    loop = ws.app.state.loop
    limiter = _RateLimiter(api.max_messages_per_s)
    client = principal.client_id

    async def body() -> None:
        while True:
            text = await receive_text(ws, max_bytes=api.max_message_bytes, where="/ws/control")
            if text is None:
                return
            if not limiter.allow():
                await ws.close(code=1008, reason=f"over {api.max_messages_per_s:g} messages per second")
                return
            reply = _handle_control(loop, client, text)
            if reply is not None:
                await ws.send_text(json.dumps(reply))

    loop.control_link_opened(client)
    try:  # the link closing (client gone, log-out, server stop) zeroes thrust at the next period
        await ws.app.state.connections.run(client, ws, body)
    except (*_GONE, asyncio.CancelledError):
        pass
    finally:
        loop.control_link_closed(client)


def _handle_control(loop: LiveLoop, client: str, text: str) -> dict | None:
    """Apply one operator message; returns an error reply or None. Never raises."""
    try:
        message = _control_message.validate_json(text)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "message"
        return {"type": "error", "detail": f"{field[:80]}: {err['msg'][:200]}"}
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
