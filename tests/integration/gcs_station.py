"""A pymavlink ground station for the camera tests: system 255 on a free UDP port of 127.0.0.1,
where the camera component sends; commands go to the camera (system 1, component 100)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest

from usvdash.mavlink.link import mavutil


class Station:
    """The ground station: system 255, listening where the camera sends."""

    def __init__(self) -> None:
        mu = mavutil()
        self.mav = mu.mavlink
        self.conn: Any = mu.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                               source_component=190, dialect="ardupilotmega")

    @property
    def port(self) -> int:
        return int(self.conn.port.getsockname()[1])

    def recv(self, kind: str, pred: Callable[[Any], bool] = lambda m: True,
             timeout_s: float = 5.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=0.1)
            if msg is not None and pred(msg):
                return msg
        pytest.fail(f"no {kind} within {timeout_s} s")

    def ask(self, command: int, *params: float, reply: str | None = None) -> tuple[int, Any]:
        """COMMAND_LONG to the camera (1, 100), sent up to three times: its acknowledgement's result,
        then the ``reply`` message it sends when accepted (None otherwise)."""
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        for _ in range(3):
            self.conn.mav.command_long_send(1, 100, command, 0, *values)
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                ack = self.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
                if ack is not None and ack.command == command:
                    got = self.recv(reply) if reply and ack.result == self.mav.MAV_RESULT_ACCEPTED else None
                    return int(ack.result), got
        pytest.fail(f"no COMMAND_ACK for command {command}")

    def command(self, command: int, *params: float) -> int:
        """The acknowledgement's result of a COMMAND_LONG to the camera."""
        return self.ask(command, *params)[0]
