"""A pymavlink peer on 127.0.0.1 for the MAVLink unit tests: a bare-bones autopilot stand-in."""

from __future__ import annotations

import threading
import time
from typing import Any

from usvdash.mavlink.link import mavutil, param_id
from usvdash.mavlink.rover import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED, MODES


class Peer:
    """Listens on a free UDP port; records what it gets; optionally answers like an autopilot.

    Args:
        answer: acknowledge commands (False: stay silent, for timeouts).
        refuse_modes: DO_SET_MODE to these modes is DENIED.
        heartbeat_hz: send autopilot heartbeats with the current mode and arming (0: none).
        max_rate_hz: SET_MESSAGE_INTERVAL faster than this is DENIED (Rover's loop-rate limit).
        arm_refusal: refuse arming with MAV_RESULT_FAILED, this STATUSTEXT first (Rover's way).
        params: PARAM_REQUEST_READ of these names is answered with PARAM_VALUE (others: silence).
    """

    def __init__(self, *, answer: bool = True, refuse_modes: tuple[str, ...] = (),
                 heartbeat_hz: float = 0.0, source_component: int = 1,
                 max_rate_hz: float = 1e9, arm_refusal: str | None = None,
                 params: dict[str, float] | None = None) -> None:
        self.max_rate_hz, self.arm_refusal = max_rate_hz, arm_refusal
        self.params = dict(params or {})
        mu = mavutil()
        self.mavlink = mu.mavlink
        self.conn: Any = mu.mavlink_connection("udpin:127.0.0.1:0", source_system=1,
                                               source_component=source_component,
                                               dialect="ardupilotmega")
        self.answer, self.refuse_modes = answer, refuse_modes
        self.mode, self.armed = "HOLD", False
        self.got: list[Any] = []
        self._lock = threading.Lock()
        self._peer_known = threading.Event()
        self._stop = threading.Event()
        self._hb_period = 1.0 / heartbeat_hz if heartbeat_hz > 0 else 0.0
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.conn.port.getsockname()[1]}"

    def wait_known(self, timeout_s: float = 3.0) -> None:
        """Until the other side has sent something (a UDP listener learns its address then)."""
        assert self._peer_known.wait(timeout_s), "no message from the other side"

    def send(self, name: str, *args: Any) -> None:
        with self._lock:
            getattr(self.conn.mav, f"{name}_send")(*args)

    def messages(self, kind: str) -> list[Any]:
        with self._lock:
            return [m for m in self.got if m.get_type() == kind]

    def wait_message(self, kind: str, pred: Any = lambda m: True, timeout_s: float = 3.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = [m for m in self.messages(kind) if pred(m)]
            if found:
                return found[-1]
            time.sleep(0.01)
        raise AssertionError(f"no {kind} matching within {timeout_s} s")

    def heartbeat(self) -> None:
        mav = self.mavlink
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self.send("heartbeat", mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                  MODES[self.mode], mav.MAV_STATE_ACTIVE)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.conn.close()

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            if self._hb_period and self._peer_known.is_set() and time.monotonic() >= next_hb:
                next_hb = time.monotonic() + self._hb_period
                self.heartbeat()
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self._peer_known.set()
            with self._lock:
                self.got.append(msg)
            if msg.get_type() == "PARAM_REQUEST_READ" and param_id(msg) in self.params:
                name = param_id(msg)
                self.send("param_value", name.encode(), self.params[name], self.mavlink.MAV_PARAM_TYPE_REAL32,
                          len(self.params), list(self.params).index(name))
            if msg.get_type() == "COMMAND_LONG" and self.answer:
                self.send("command_ack", msg.command, self._result(msg), 0, 0,
                          msg.get_srcSystem(), msg.get_srcComponent())

    def _result(self, msg: Any) -> int:
        mav = self.mavlink
        if msg.command == mav.MAV_CMD_DO_SET_MODE:
            name = {v: k for k, v in MODES.items()}[int(msg.param2)]
            if name in self.refuse_modes:
                return int(mav.MAV_RESULT_DENIED)
            self.mode = name
        elif msg.command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 >= 0.5 and self.arm_refusal:
                self.send("statustext", 2, self.arm_refusal.encode(), 0, 0)
                return int(mav.MAV_RESULT_FAILED)
            self.armed = msg.param1 >= 0.5
        elif msg.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL and 0 < msg.param2 < 1e6 / self.max_rate_hz:
            return int(mav.MAV_RESULT_DENIED)
        return int(mav.MAV_RESULT_ACCEPTED)
