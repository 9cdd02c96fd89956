"""The viser 3D scene, shown through the dashboard.

viser runs its own unauthenticated server; we bind it to 127.0.0.1 and proxy its page (HTTP) and
its WebSocket under ``/viz/`` of the authenticated API, so remote viewers never reach it directly.
"""

from __future__ import annotations

import asyncio
import contextlib

import httpx
import websockets
from fastapi import APIRouter, HTTPException, Request, Response, WebSocket, WebSocketDisconnect
from websockets.exceptions import ConnectionClosed

from usvdash.api.auth import origin_allowed
from usvdash.api.deps import Viewer

router = APIRouter()


def _viser_port(app) -> int:
    scene = app.state.scene
    if scene is None:
        raise HTTPException(404, "the 3D scene is disabled (api.enable_viser = false)")
    return scene.port


@router.get("/viz/{path:path}")
async def viz_http(path: str, request: Request, who: Viewer) -> Response:
    port = _viser_port(request.app)
    async with httpx.AsyncClient(timeout=10.0) as client:
        upstream = await client.get(f"http://127.0.0.1:{port}/{path}", params=request.query_params)
    headers = {k: v for k, v in upstream.headers.items() if k.lower() in ("content-type", "cache-control")}
    return Response(upstream.content, status_code=upstream.status_code, headers=headers)


@router.websocket("/viz")
async def viz_ws(ws: WebSocket) -> None:
    app = ws.app
    if not origin_allowed(ws, app.state.settings.api.allowed_origins) or app.state.auth.authenticate(ws) is None:
        await ws.close(code=4401)
        return
    if app.state.scene is None:
        await ws.close(code=4404)
        return
    protocols = [p.strip() for p in ws.headers.get("sec-websocket-protocol", "").split(",") if p.strip()]
    port = app.state.scene.port
    async with websockets.connect(
        f"ws://127.0.0.1:{port}", subprotocols=protocols or None, max_size=50 * 2**20, compression=None
    ) as upstream:
        await ws.accept(subprotocol=upstream.subprotocol)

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

        async def quietly(pump) -> None:  # either side closing ends the proxy; not an error
            with contextlib.suppress(WebSocketDisconnect, ConnectionClosed, RuntimeError):
                await pump()

        tasks = [asyncio.create_task(quietly(down)), asyncio.create_task(quietly(up))]
        _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for task in pending:
            task.cancel()
            with contextlib.suppress(BaseException):
                await task
