"""The open WebSockets per client id, so that a log-out or an expired session closes them."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from fastapi import FastAPI, WebSocket

CLOSE_SESSION_ENDED = 4401


class Connections:
    def __init__(self) -> None:
        self._by_client: dict[str, set[WebSocket]] = {}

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
    app.state.loop.release_lease(client_id)  # releasing a lease not held changes nothing
