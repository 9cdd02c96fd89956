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

from usvdash.api.admission import admit, first_of, message_allowed, read_messages, receive_text
from usvdash.api.link_clock import LinkClock
from usvdash.api.rate_limit import TokenBucket
from usvdash.api.schemas import EstopMessage, HeartbeatMessage, ManualMessage
from usvdash.api.video_socket import stream_video
from usvdash.config import RateSettings
from usvdash.control.supervisor import SupervisorError
from usvdash.live import LiveLoop
from usvdash.operator import LoopUnavailable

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
            await stream_video(ws, principal.client_id, adaptive=ws.query_params.get("ack") == "1")

    await ws.app.state.connections.run(principal.client_id, ws, body)


@router.websocket("/ws/telemetry")
async def telemetry(ws: WebSocket) -> None:
    principal = await admit(ws)
    if principal is None:
        return
    loop = ws.app.state.loop

    async def send_samples() -> None:
        async for sample in loop.bus.stream("telemetry", min_interval_s=TELEMETRY_INTERVAL_S):
            status = loop.status()
            status["role"] = principal.role
            status["you_hold_lease"] = status["lease_holder"] == principal.client_id
            await ws.send_text(json.dumps({**sample, "status": status}))

    async def body() -> None:
        with contextlib.suppress(*_GONE):  # a binary frame closes it with 1003
            await first_of(send_samples(), read_messages(ws, principal.client_id, where="/ws/telemetry"))

    await ws.app.state.connections.run(principal.client_id, ws, body)


@router.websocket("/ws/control")
async def control(ws: WebSocket) -> None:
    principal = await admit(ws, operator=True)
    if principal is None:
        return
    api = ws.app.state.settings.api
    loop = ws.app.state.loop
    per_socket = RateSettings(per_s=api.max_messages_per_s, burst=max(1.0, api.max_messages_per_s))
    limiter = TokenBucket.full(per_socket, time.monotonic())  # this socket's own cap, bursts of 1 s
    client = principal.client_id
    clock = LinkClock(stall_s=ws.app.state.settings.safety.heartbeat_timeout_s)

    async def body() -> None:
        while True:
            text = await receive_text(ws, max_bytes=api.max_message_bytes, where="/ws/control")
            if text is None:
                return
            arrival_s = time.monotonic()
            message, error = _parse_control(text)
            if not isinstance(message, EstopMessage):  # stopping is never refused or limited
                kind = "other" if message is None else message.type
                if not await message_allowed(ws, client, kind):
                    return
                if limiter.take(arrival_s) > 0.0:
                    await ws.close(code=1008, reason=f"over {api.max_messages_per_s:g} messages per second")
                    return
            reply = error if message is None else _apply_control(loop, client, message, clock, arrival_s)
            if reply is not None:
                await ws.send_text(json.dumps(reply))

    loop.control_link_opened(client)
    try:  # the link closing (client gone, log-out, server stop) zeroes thrust at the next period
        await ws.app.state.connections.run(client, ws, body)
    except (*_GONE, asyncio.CancelledError):
        pass
    finally:
        loop.control_link_closed(client)


_ControlMessage = HeartbeatMessage | ManualMessage | EstopMessage


def _parse_control(text: str) -> tuple[_ControlMessage | None, dict | None]:
    """The message, or None and the error reply naming the field."""
    try:
        return _control_message.validate_json(text), None
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "message"
        return None, {"type": "error", "detail": f"{field[:80]}: {err['msg'][:200]}"}


def _apply_control(loop: LiveLoop, client: str, message: _ControlMessage, clock: LinkClock,
                   arrival_s: float) -> dict | None:
    """Apply one operator message; returns an error reply or None. Never raises."""
    try:
        sent_s = None
        if not isinstance(message, EstopMessage) and message.t_ms is not None:
            sent_s = clock.sent_s(message.t_ms, arrival_s)
            if sent_s is None:
                return None  # sent while the link or the server was stalled: a backlog, not a sign of life
        if isinstance(message, EstopMessage):
            loop.estop(client)
        elif isinstance(message, ManualMessage):
            loop.manual(client, message.surge, message.yaw, sent_s=sent_s)
        else:
            loop.heartbeat(client, sent_s=sent_s)
    except (SupervisorError, ValueError, LoopUnavailable) as exc:  # a dead loop process: said, not raised
        return {"type": "error", "detail": str(exc)}
    return None
