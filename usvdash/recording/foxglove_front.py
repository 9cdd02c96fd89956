"""A WebSocket front for the Foxglove server that also speaks to clients of the older subprotocol.

``foxglove-sdk`` (0.30) only accepts the ``foxglove.sdk.v1`` subprotocol and answers anything else
with ``400 Missing expected sec-websocket-protocol header``, which locks out Foxglove Studio 1.x,
Lichtblick releases before December 2025 and ``@foxglove/ws-protocol`` clients, which offer
``foxglove.websocket.v1``. Both names stand for the same protocol (ws-protocol's spec, v1), so this
front accepts either (or none), opens one connection per client to the SDK's server with
``foxglove.sdk.v1`` and relays the frames unchanged both ways. It runs its own asyncio loop on its
own thread and binds loopback only, like the SDK's server behind it.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Sequence
from typing import Any

from websockets.asyncio.client import connect
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed, NegotiationError
from websockets.typing import Subprotocol

log = logging.getLogger(__name__)

SDK_SUBPROTOCOL = Subprotocol("foxglove.sdk.v1")
SUBPROTOCOLS = (SDK_SUBPROTOCOL, Subprotocol("foxglove.sdk.v1.1"), Subprotocol("foxglove.websocket.v1"))
"""What a client may ask for, in the order the front prefers them."""


class SubprotocolFront:
    """Listens on ``host:port`` and relays each client to the SDK's server on ``127.0.0.1:upstream_port``.

    Args:
        host: loopback (the caller checks).
        port: 0: any free one (``port`` tells which).
        upstream_port: the ``foxglove-sdk`` server's port.
    """

    def __init__(self, host: str, port: int, upstream_port: int) -> None:
        self._upstream = f"ws://127.0.0.1:{upstream_port}"
        self._loop = asyncio.new_event_loop()
        self._server: Server | None = None
        started = threading.Event()
        failure: list[BaseException] = []

        async def start() -> Server:
            return await serve(self._relay, host, port, select_subprotocol=_select, max_size=None,
                               compression=None)

        def run() -> None:
            asyncio.set_event_loop(self._loop)
            try:
                self._server = self._loop.run_until_complete(start())
            except BaseException as exc:  # the port is taken: the caller raises it
                failure.append(exc)
                self._loop.close()
                started.set()
                return
            started.set()
            try:
                self._loop.run_forever()
            finally:
                self._loop.run_until_complete(self._loop.shutdown_asyncgens())
                self._loop.close()

        self._thread = threading.Thread(target=run, name="usvdash-foxglove-front", daemon=True)
        self._thread.start()
        started.wait(10)
        if failure:
            raise failure[0]
        if self._server is None:
            raise RuntimeError("the Foxglove WebSocket front did not start within 10 s")

    @property
    def port(self) -> int:
        assert self._server is not None
        return int(next(iter(self._server.sockets)).getsockname()[1])

    async def _relay(self, client: ServerConnection) -> None:
        try:
            async with connect(self._upstream, subprotocols=[SDK_SUBPROTOCOL], max_size=None,
                               compression=None, open_timeout=10) as upstream:
                await _pump_both(client, upstream)
        except (OSError, ConnectionClosed, TimeoutError) as exc:
            log.info("Foxglove client %s: %s", client.remote_address, exc)

    def close(self) -> None:
        """Stop listening, close every relay, stop the thread."""
        server = self._server
        if server is not None:
            async def stop() -> None:
                server.close()
                await server.wait_closed()

            with contextlib.suppress(Exception):
                asyncio.run_coroutine_threadsafe(stop(), self._loop).result(10)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10)


def _select(_connection: ServerConnection, offered: Sequence[Subprotocol]) -> Subprotocol | None:
    """The first of ``SUBPROTOCOLS`` the client offers; a client that offers none gets none (and the
    same protocol), one that offers only others is refused (400)."""
    for name in SUBPROTOCOLS:
        if name in offered:
            return name
    if offered:
        raise NegotiationError(f"unsupported subprotocols {', '.join(offered)}; use one of {', '.join(SUBPROTOCOLS)}")
    return None


async def _pump_both(a: Any, b: Any) -> None:
    """Relay frames a -> b and b -> a until either side closes; then close the other."""
    async def pump(src: Any, dst: Any) -> None:
        with contextlib.suppress(ConnectionClosed):
            async for frame in src:
                await dst.send(frame)

    tasks = [asyncio.ensure_future(pump(a, b)), asyncio.ensure_future(pump(b, a))]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for ws in (a, b):
            await ws.close()
