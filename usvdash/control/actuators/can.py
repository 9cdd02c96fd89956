"""Two VESC motor controllers on a CAN bus, driven by current (python-can).

VESC CAN framing (vedderb/bldc ``comm_can.c``; REFERENCE.md 6): an *extended* frame with
``arbitration_id = (command << 8) | controller_id`` and a big-endian int32 payload; for
``CAN_PACKET_SET_CURRENT`` (command 1) the value is the motor current in milliamperes
(``current_a * 1000``). A VESC stops on its own after ~0.5 s without commands, so the last
command is resent at ~50 Hz from a thread of ours; it also expires here: 0.5 s after the last
``send()`` we send zero current, so a stalled control loop cannot leave the thrusters on.

Thrust to current is linear: ``I = T / n_per_a``, clipped to ``+-max_current_a``. Measure
``n_per_a`` for your propeller on a thrust stand (docs/hardware.md).
"""

from __future__ import annotations

import logging
import math
import struct
import time
from typing import Any

import can

from usvdash.control.actuators.resend import CommandResender
from usvdash.errors import ConfigError
from usvdash.types import Thrust

log = logging.getLogger(__name__)

CAN_PACKET_SET_CURRENT = 1
"""VESC ``CAN_PACKET_ID`` for current control (``comm_can.h``)."""


def vesc_arbitration_id(command: int, controller_id: int) -> int:
    """Extended CAN id of a VESC command: ``(command << 8) | controller_id``."""
    return (command << 8) | controller_id


def encode_current(controller_id: int, current_a: float) -> can.Message:
    """A ``SET_CURRENT`` frame: big-endian int32 of the current in mA."""
    payload = struct.pack(">i", int(round(current_a * 1000.0)))
    return can.Message(
        arbitration_id=vesc_arbitration_id(CAN_PACKET_SET_CURRENT, controller_id),
        data=payload,
        is_extended_id=True,
    )


class VescCanActuator:
    """Left and right thrusters as two VESCs in current control.

    Args:
        channel: python-can channel ("can0" for socketcan, any name for the virtual bus).
        interface: python-can interface ("socketcan", "virtual", "slcan", "pcan", ...).
        left_id, right_id: the VESCs' controller ids (0..255, distinct).
        max_current_a: motor current limit per side, both directions (A).
        n_per_a: thrust per ampere of the propeller (N/A).
        resend_hz: resend rate of the last command (VESC timeout is ~0.5 s).
        expiry_s: without ``send()`` for this long, zero current is sent.
        invert_left, invert_right: flip a side whose motor is wired or propped in reverse.
        bitrate: passed to python-can when given (socketcan takes it from ``ip link``).
        bus: an existing ``can.BusABC`` to use instead of opening one (not shut down by us).
    """

    def __init__(
        self,
        channel: str = "can0",
        interface: str = "socketcan",
        left_id: int = 1,
        right_id: int = 2,
        max_current_a: float = 20.0,
        n_per_a: float = 2.0,
        *,
        resend_hz: float = 50.0,
        expiry_s: float = 0.5,
        invert_left: bool = False,
        invert_right: bool = False,
        bitrate: int | None = None,
        bus: can.BusABC | None = None,
    ) -> None:
        for field, cid in (("left_id", left_id), ("right_id", right_id)):
            if isinstance(cid, bool) or not isinstance(cid, int) or not 0 <= cid <= 255:
                raise ConfigError(f"actuator can.{field} must be an integer 0..255, got {cid!r}")
        if left_id == right_id:
            raise ConfigError(f"actuator can.left_id and right_id must differ, both are {left_id}")
        for field, value, hi in (
            ("max_current_a", max_current_a, 500.0),
            ("n_per_a", n_per_a, 1000.0),
            ("resend_hz", resend_hz, 1000.0),
            ("expiry_s", expiry_s, 10.0),
        ):
            if not (isinstance(value, int | float) and math.isfinite(value) and 0 < value <= hi):
                raise ConfigError(f"actuator can.{field} must be in (0, {hi}], got {value!r}")
        self.left_id, self.right_id = left_id, right_id
        self.max_current_a, self.n_per_a = float(max_current_a), float(n_per_a)
        self.expiry_s = float(expiry_s)
        self._signs = (-1.0 if invert_left else 1.0, -1.0 if invert_right else 1.0)
        self._own_bus = bus is None
        if bus is None:
            kwargs: dict[str, Any] = {"channel": channel, "interface": interface}
            if bitrate is not None:
                kwargs["bitrate"] = bitrate
            try:
                bus = can.Bus(**kwargs)
            except (can.CanError, OSError, ValueError, ImportError) as exc:
                raise ConfigError(
                    f"actuator can: cannot open interface '{interface}' channel '{channel}': {exc}"
                    " (for socketcan: sudo ip link set can0 up type can bitrate 500000)"
                ) from exc
        self._bus = bus
        self._last_error_log_s = -math.inf
        self.frames_sent = 0
        self.send_errors = 0
        self._resender: CommandResender[tuple[float, float]] = CommandResender(
            self._write, (0.0, 0.0), float(resend_hz), self.expiry_s, "vesc-can"
        )
        self._closed = False

    # ------------------------------------------------------------------ Actuator
    def send(self, thrust: Thrust) -> None:
        """Set the command resent at ``resend_hz``; non-finite thrust gives zero on both sides."""
        self._resender.set(self.currents_for(thrust))

    def stop(self) -> None:
        """Zero current now (both sides), and keep resending zero until the next ``send``."""
        self._resender.stop_now()

    def close(self) -> None:
        """Stop the resend thread after a last zero; shut the bus (if we opened it)."""
        if self._closed:
            return
        self._closed = True
        self._resender.close()
        if self._own_bus:
            self._bus.shutdown()

    # ------------------------------------------------------------------ helpers
    def currents_for(self, thrust: Thrust) -> tuple[float, float]:
        """Per-side current in A: ``I = sign * T / n_per_a`` clipped to ``+-max_current_a``."""
        left, right = float(thrust.left_n), float(thrust.right_n)
        if not (math.isfinite(left) and math.isfinite(right)):
            return (0.0, 0.0)
        lim = self.max_current_a
        return (
            min(max(self._signs[0] * left / self.n_per_a, -lim), lim),
            min(max(self._signs[1] * right / self.n_per_a, -lim), lim),
        )

    @property
    def currents_a(self) -> tuple[float, float]:
        """The currents the resend thread is sending now (zero once expired)."""
        return self._resender.current()

    def _write(self, currents: tuple[float, float]) -> None:
        frames = (
            encode_current(self.left_id, currents[0]),
            encode_current(self.right_id, currents[1]),
        )
        for frame in frames:  # called by the resender, one write at a time
            try:
                self._bus.send(frame, timeout=0.01)
                self.frames_sent += 1
            except can.CanError as exc:
                self.send_errors += 1
                now = time.monotonic()
                if now - self._last_error_log_s > 1.0:
                    self._last_error_log_s = now
                    log.warning("CAN send failed (%d so far): %s", self.send_errors, exc)
