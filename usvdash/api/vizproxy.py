"""The viser 3D scene, shown through the dashboard.

viser runs its own unauthenticated server; we bind it to 127.0.0.1 and proxy its page (HTTP) and
its WebSocket under ``/viz/`` of the authenticated API, so remote viewers never reach it directly.
"""

from __future__ import annotations

import asyncio
import contextlib
import re
from collections.abc import Awaitable, Callable

import httpx
import websockets
from fastapi import (
    APIRouter,
    FastAPI,
    HTTPException,
    Request,
    Response,
    WebSocket,
    WebSocketDisconnect,
)
from websockets.asyncio.client import ClientConnection
from websockets.exceptions import ConnectionClosed
from websockets.typing import Subprotocol

from usvdash.api.admission import admit
from usvdash.api.deps import Viewer

router = APIRouter()


def _viser_port(app: FastAPI) -> int:
    scene = app.state.scene
    if scene is None:
        raise HTTPException(404, "the 3D scene is disabled (api.enable_viser = false)")
    return scene.port


_SAFE_PATH = re.compile(r"[A-Za-z0-9._~/-]{0,512}")
_SAFE_QUERY = re.compile(r"[A-Za-z0-9._~=&%+-]{0,1024}")


def _checked_path(path: str, query: str) -> str:
    """Only plain relative file paths reach viser: no control characters, '..', '//' or schemes."""
    if (not _SAFE_PATH.fullmatch(path) or path.startswith("/") or "//" in path
            or any(part in (".", "..") for part in path.split("/"))):
        raise HTTPException(400, "path: only letters, digits and . _ ~ / - are allowed, without '..'")
    if not _SAFE_QUERY.fullmatch(query):
        raise HTTPException(400, "query: only letters, digits and . _ ~ = & % + - are allowed")
    return path + (f"?{query}" if query else "")


@router.get("/viz/{path:path}")
async def viz_http(path: str, request: Request, who: Viewer) -> Response:
    port = _viser_port(request.app)
    target = _checked_path(path, request.url.query)
    try:
        async with httpx.AsyncClient(timeout=10.0) as client:
            upstream = await client.get(f"http://127.0.0.1:{port}/{target}")
    except httpx.HTTPError as exc:
        raise HTTPException(502, f"the 3D scene did not answer: {type(exc).__name__}") from None
    headers = {k: v for k, v in upstream.headers.items() if k.lower() in ("content-type", "cache-control")}
    return Response(upstream.content, status_code=upstream.status_code, headers=headers)


@router.websocket("/viz")
async def viz_ws(ws: WebSocket) -> None:
    app = ws.app
    principal = await admit(ws, accept=False)
    if principal is None:
        return
    if app.state.scene is None:
        await ws.close(code=4404)
        return
    protocols = [Subprotocol(p.strip()) for p in ws.headers.get("sec-websocket-protocol", "").split(",")
                 if p.strip()]
    port = app.state.scene.port
    try:
        upstream = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=protocols or None,
                                            max_size=50 * 2**20, compression=None, open_timeout=10)
    except (OSError, TimeoutError, websockets.exceptions.WebSocketException):
        await ws.close(code=4502, reason="the 3D scene did not answer")
        return
    with app.state.connections.track(principal.client_id, ws):
        async with upstream:
            await ws.accept(subprotocol=upstream.subprotocol)
            await _pump(ws, upstream)


async def _pump(ws: WebSocket, upstream: ClientConnection) -> None:
    """Copy messages both ways until either side closes."""
    async def down() -> None:
        async for message in upstream:
            if isinstance(message, bytes):
                await ws.send_bytes(message)
            else:
                await ws.send_text(message)

    async def up() -> None:
        while True:
            message = await ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            await upstream.send(data if data is not None else message.get("text", ""))

    async def quietly(pump: Callable[[], Awaitable[None]]) -> None:  # either side closing ends the proxy; not an error
        with contextlib.suppress(WebSocketDisconnect, ConnectionClosed, RuntimeError):
            await pump()

    tasks = [asyncio.create_task(quietly(down)), asyncio.create_task(quietly(up))]
    _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    for task in pending:
        task.cancel()
        with contextlib.suppress(BaseException):
            await task
