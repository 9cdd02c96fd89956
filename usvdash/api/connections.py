"""The open WebSockets per client id, so that a log-out, an expired session or the server's stop
closes them, and so that one client or all together cannot open more than ``api.limits`` allows
(closed with 1013 and the setting's name).

A handler runs its body through ``Connections.run``: when the server stops (``stop``), every body
is cancelled, its ``finally`` runs (the control socket's zeroes thrust), the socket gets a close
frame (1001) and the handler returns normally, so uvicorn never waits on a handler whose client
left and no ``CancelledError`` reaches its log.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Awaitable, Callable, Iterator

from fastapi import FastAPI, WebSocket

from usvdash.config import LimitSettings

CLOSE_SESSION_ENDED = 4401
CLOSE_GOING_AWAY = 1001
CLOSE_TRY_LATER = 1013
CLOSE_FRAME_TIMEOUT_S = 0.2
"""A close frame to a client that stopped reading waits on a full buffer: give up after this."""


class Connections:
    def __init__(self) -> None:
        self._by_client: dict[str, set[WebSocket]] = {}
        self._handlers: set[asyncio.Task[None]] = set()
        self._stopping = asyncio.Event()

    @property
    def stopping(self) -> bool:
        return self._stopping.is_set()

    async def run(self, client_id: str, ws: WebSocket, body: Callable[[], Awaitable[None]]) -> None:
        """Run a socket handler's ``body`` while ``ws`` is tracked, until it ends or the server stops.

        Errors of ``body`` propagate; the server's stop is not an error (the body is cancelled, the
        socket closed with 1001, and this returns).
        """
        if self._stopping.is_set():
            await _close_quietly(ws, CLOSE_GOING_AWAY, "server stopping")
            return
        over = self.over_cap(client_id, ws.app.state.settings.api.limits)
        if over is not None:
            await _close_quietly(ws, CLOSE_TRY_LATER, over)
            return
        me = asyncio.current_task()
        if me is not None:
            self._handlers.add(me)
        try:
            with self.track(client_id, ws):
                work = asyncio.ensure_future(body())
                stop = asyncio.ensure_future(self._stopping.wait())
                try:
                    await asyncio.wait({work, stop}, return_when=asyncio.FIRST_COMPLETED)
                finally:
                    stop.cancel()
                    if not work.done():
                        work.cancel()
                        with contextlib.suppress(asyncio.CancelledError):
                            await work
                if work.cancelled():
                    await _close_quietly(ws, CLOSE_GOING_AWAY, "server stopping")
                else:
                    work.result()
        finally:
            if me is not None:
                self._handlers.discard(me)

    async def stop(self, timeout_s: float) -> int:
        """The server is stopping: end every handler run through ``run`` within ``timeout_s``.

        Returns how many were still running after it (cancelled, as uvicorn would).
        """
        self._stopping.set()
        handlers = set(self._handlers)
        if not handlers:
            return 0
        _, pending = await asyncio.wait(handlers, timeout=timeout_s)
        for task in pending:
            task.cancel()
        return len(pending)

    def over_cap(self, client_id: str, limits: LimitSettings) -> str | None:
        """Why one more socket of ``client_id`` is refused (``api.limits.max_sockets_*``), or None."""
        if self.count(client_id) >= limits.max_sockets_per_client:
            n = limits.max_sockets_per_client
            return f"too many sockets of this client (api.limits.max_sockets_per_client: {n})"
        if self.count() >= limits.max_sockets_total:
            return f"too many sockets on this server (api.limits.max_sockets_total: {limits.max_sockets_total})"
        return None

    def count(self, client_id: str | None = None) -> int:
        if client_id is not None:
            return len(self._by_client.get(client_id, ()))
        return sum(len(s) for s in self._by_client.values())

    @contextlib.contextmanager
    def track(self, client_id: str, ws: WebSocket) -> Iterator[None]:
        """Register ``ws`` under ``client_id`` for the duration of the ``with`` block."""
        self._by_client.setdefault(client_id, set()).add(ws)
        try:
            yield
        finally:
            sockets = self._by_client.get(client_id)
            if sockets is not None:
                sockets.discard(ws)
                if not sockets:
                    del self._by_client[client_id]

    async def close_client(self, client_id: str, reason: str = "session ended") -> int:
        """Close every socket of ``client_id`` with 4401; returns how many were open."""
        sockets = list(self._by_client.get(client_id, ()))
        for ws in sockets:
            with contextlib.suppress(Exception):  # already closing: nothing left to do
                await ws.close(code=CLOSE_SESSION_ENDED, reason=reason)
        return len(sockets)


async def end_client(app: FastAPI, client_id: str, reason: str) -> None:
    """A session ended: close its sockets (4401) and release its control lease if it held one."""
    await app.state.connections.close_client(client_id, reason)
    peers = getattr(app.state, "rtc_peers", None)
    if peers is not None:  # its WebRTC viewers too: they were signalled with this session
        await peers.close_client(client_id)
    app.state.loop.release_lease(client_id)  # releasing a lease not held changes nothing


async def _close_quietly(ws: WebSocket, code: int, reason: str) -> None:
    """A close frame if the socket still takes one; the peer may be gone or not reading."""
    with contextlib.suppress(Exception):
        await asyncio.wait_for(ws.close(code=code, reason=reason), CLOSE_FRAME_TIMEOUT_S)
