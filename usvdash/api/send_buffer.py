"""Cut a WebSocket's send buffers, so a viewer that stops reading holds kilobytes in flight, not MBs.

ASGI hands the app no socket. uvicorn's protocol object, which owns the transport, is reached
through the ``send`` callable Starlette wraps around it (the closures of its wrappers, at most
``MAX_HOPS`` deep). When it cannot be found (another server, another Starlette), nothing is
changed and the viewer is bounded only by the kernel's buffers; ``limit_send_buffer`` says so.
"""

from __future__ import annotations

import logging
import socket
from typing import Any

from fastapi import WebSocket

log = logging.getLogger(__name__)

MAX_HOPS = 16


def _transport(ws: WebSocket) -> Any:
    pending: list[Any] = [ws._send]
    for _ in range(MAX_HOPS):
        if not pending:
            return None
        fn = pending.pop()
        owner = getattr(fn, "__self__", None)
        transport = getattr(owner, "transport", None)
        if transport is not None:
            return transport
        for cell in getattr(fn, "__closure__", None) or ():
            try:
                value = cell.cell_contents
            except ValueError:  # an empty cell
                continue
            if callable(value):
                pending.append(value)
    return None


def limit_send_buffer(ws: WebSocket, max_bytes: int) -> bool:
    """Set the kernel's send buffer and the transport's write limit of ``ws`` to ``max_bytes``;
    returns whether it could."""
    transport = _transport(ws)
    if transport is None:
        log.debug("no transport behind this WebSocket: its send buffer is left as it is")
        return False
    try:
        transport.set_write_buffer_limits(high=max_bytes)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, max_bytes)
    except (OSError, AttributeError, ValueError) as exc:
        log.debug("could not cut the send buffer: %s", exc)
        return False
    return True
