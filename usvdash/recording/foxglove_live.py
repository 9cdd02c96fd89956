"""``usvdash serve --foxglove``: the recording's topics live in Foxglove, over its WebSocket protocol.

A ``FoxgloveLive`` is a recorder tap: the recorder's thread hands it every message it writes (the
same topics, schemas and JSON as the MCAP file), and it logs them on a ``foxglove-sdk`` WebSocket
server bound to 127.0.0.1 (default port 8765). The server has no authentication of its own: reach
it from another machine through an SSH tunnel (docs/recording.md), never by binding it wider.
Messages on a topic nobody subscribes to are not even serialised again.

Clients connect to a ``SubprotocolFront`` (``foxglove_front.py``) on the public port, which accepts
the SDK's ``foxglove.sdk.v1`` and the older ``foxglove.websocket.v1`` (Foxglove Studio 1.x,
Lichtblick before December 2025, ``@foxglove/ws-protocol``) and relays to the SDK's server on a
loopback port of its own.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

from usvdash.errors import ConfigError
from usvdash.recording.foxglove_front import SubprotocolFront
from usvdash.recording.records import TOPICS, Topic
from usvdash.recording.schemas import schema_bytes

log = logging.getLogger(__name__)

LOOPBACK = ("127.0.0.1", "localhost", "::1")


class FoxgloveLive:
    """A Foxglove WebSocket server with one channel per recorded topic.

    Args:
        port: TCP port (0: any free one; ``port`` tells which).
        host: loopback only (the server has no authentication).
        topics: the channels to advertise (default: all of ``records.TOPICS``).
    """

    def __init__(self, port: int = 8765, host: str = "127.0.0.1", topics: Sequence[Topic] = TOPICS) -> None:
        if host not in LOOPBACK:
            raise ConfigError(f"Foxglove server host must be loopback ({', '.join(LOOPBACK)}), got '{host}':"
                              " it has no authentication; reach it through an SSH tunnel")
        try:
            import foxglove
        except ImportError as exc:  # pragma: no cover - a dependency of usvdash
            raise ConfigError(f"--foxglove needs the foxglove-sdk package: pip install foxglove-sdk ({exc})") from None
        self._context = foxglove.Context()
        self._channels: dict[str, Any] = {}
        for t in topics:
            schema = foxglove.Schema(name=t.schema_name, encoding="jsonschema", data=schema_bytes(t.schema))
            self._channels[t.name] = foxglove.Channel(t.name, schema=schema, message_encoding="json",
                                                      context=self._context)
        self._server = foxglove.start_server(name="usvdash", host="127.0.0.1", port=0, context=self._context)
        try:
            self._front = SubprotocolFront(host, port, int(self._server.port))
        except OSError as exc:
            self._server.stop()
            raise ConfigError(f"recording.foxglove_port {port} cannot be opened on {host}: {exc}") from None
        log.info("Foxglove WebSocket server on ws://%s:%d", host, self.port)

    @property
    def port(self) -> int:
        """The port clients connect to (the front)."""
        return self._front.port

    @property
    def sdk_port(self) -> int:
        """The SDK server's own loopback port (``foxglove.sdk.v1`` only)."""
        return int(self._server.port)

    def __call__(self, topic: str, log_time_ns: int, data: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is not None and channel.has_sinks():
            channel.log(data, log_time=log_time_ns)

    def close(self) -> None:
        self._front.close()
        self._server.stop()
