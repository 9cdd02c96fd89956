"""One MAVLink connection, shared by everything that names the same connection string.

A reader thread keeps the latest message of each type with its arrival time (monotonic
seconds), so a reader asks "what is the newest ATTITUDE and how old is it" and never blocks; a
heartbeat thread announces us at ``heartbeat_hz`` (a ground station: system 255, 1 Hz;
REFERENCE.md 6); ``command`` sends a ``COMMAND_LONG`` and waits for its ``COMMAND_ACK``,
resending (with ``confirmation`` counting up, as the protocol asks) until ``timeout_s`` runs out.

``open_link`` returns the one link for a connection string, counting its users: the navigation
source and the actuator of one boat share a socket (a UDP port can be bound once), and the
socket closes when the last user closes.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from usvdash.errors import ConfigError

log = logging.getLogger(__name__)

Message = Any
"""A pymavlink message object (``msg.get_type()``, its fields as attributes)."""


def mavutil() -> Any:
    """pymavlink's ``mavutil`` with the ardupilotmega dialect on MAVLink 2.

    MAVLink 2 is needed for ids above 255 (``CAMERA_TRACKING_IMAGE_STATUS`` is 275); it also
    parses MAVLink 1 frames.
    """
    os.environ.setdefault("MAVLINK20", "1")
    try:
        from pymavlink import mavutil as mu
    except ImportError as exc:  # a base dependency, but an install may have dropped it
        raise ConfigError("MAVLink needs pymavlink: pip install pymavlink") from exc
    if getattr(mu, "current_dialect", None) != "ardupilotmega" or mu.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
        mu.set_dialect("ardupilotmega")
    return mu


@dataclass(frozen=True)
class CommandResult:
    """The ``COMMAND_ACK`` of one command: ``result`` (MAV_RESULT) and its name."""

    command: int
    result: int
    result_name: str

    @property
    def accepted(self) -> bool:
        return self.result == 0  # MAV_RESULT_ACCEPTED


class CommandTimeout(TimeoutError):
    """No ``COMMAND_ACK`` for a command within its timeout."""


class MavlinkLink:
    """A pymavlink connection with a reader thread and a heartbeat.

    Args:
        connection: a pymavlink connection string ("udpout:127.0.0.1:14550", "udpin:0.0.0.0:14550",
            "tcp:127.0.0.1:5760", "/dev/ttyACM0").
        source_system, source_component: our ids (255/190: a ground station).
        target_system, target_component: the peer's ids (commands go there; with
            ``accept_any``, messages from any system are kept).
        heartbeat_type: our ``MAV_TYPE`` (6: GCS; 30: camera).
        heartbeat_hz: our heartbeat rate (0: none).
        baud: serial connections only.
    """

    def __init__(
        self,
        connection: str,
        *,
        source_system: int = 255,
        source_component: int = 190,
        target_system: int = 1,
        target_component: int = 1,
        heartbeat_type: int = 6,
        heartbeat_hz: float = 1.0,
        baud: int = 115200,
        accept_any: bool = False,
    ) -> None:
        mu = mavutil()
        self.mavlink = mu.mavlink
        self.connection = connection
        self.target = (int(target_system), int(target_component))
        self.source = (int(source_system), int(source_component))
        self._accept_any = accept_any
        try:
            self._conn: Any = mu.mavlink_connection(
                connection, baud=baud, source_system=source_system,
                source_component=source_component, dialect="ardupilotmega",
            )
        except (OSError, ValueError) as exc:
            raise ConfigError(f"mavlink: cannot open '{connection}': {exc}") from exc
        self._send_lock = threading.Lock()
        self._lock = threading.Lock()
        self._latest: dict[str, tuple[Message, float]] = {}
        self._counts: dict[str, int] = {}
        self._acks: dict[int, tuple[threading.Event, list[Message]]] = {}
        self._listeners: list[Callable[[Message], None]] = []
        self._heartbeat_type = int(heartbeat_type)
        self._heartbeat_period_s = 1.0 / heartbeat_hz if heartbeat_hz > 0 else math.inf
        self._stop = threading.Event()
        self._users = 1
        self.write_errors = 0
        self._threads = [
            threading.Thread(target=self._read_loop, name="mavlink-rx", daemon=True),
            threading.Thread(target=self._heartbeat_loop, name="mavlink-hb", daemon=True),
        ]
        for t in self._threads:
            t.start()

    # ------------------------------------------------------------------ reading
    def latest(self, msg_type: str) -> tuple[Message, float] | None:
        """The newest ``msg_type`` message and its arrival time (``time.monotonic()``), or None."""
        with self._lock:
            return self._latest.get(msg_type)

    def age_s(self, msg_type: str, now_mono_s: float | None = None) -> float | None:
        """Seconds since the newest ``msg_type`` arrived; None when none ever did."""
        got = self.latest(msg_type)
        if got is None:
            return None
        now = time.monotonic() if now_mono_s is None else now_mono_s
        return max(0.0, now - got[1])

    def count(self, msg_type: str) -> int:
        """How many ``msg_type`` messages arrived."""
        with self._lock:
            return self._counts.get(msg_type, 0)

    def add_listener(self, callback: Callable[[Message], None]) -> Callable[[Message], None]:
        """Call ``callback(msg)`` from the reader thread for every message kept; returns it."""
        with self._lock:
            self._listeners.append(callback)
        return callback

    def remove_listener(self, callback: Callable[[Message], None]) -> None:
        with self._lock:
            if callback in self._listeners:
                self._listeners.remove(callback)

    # ------------------------------------------------------------------ writing
    def send(self, name: str, *args: Any, **kwargs: Any) -> None:
        """``conn.mav.<name>_send(*args)``, one writer at a time; failures counted, not raised."""
        with self._send_lock:
            try:
                getattr(self._conn.mav, f"{name}_send")(*args, **kwargs)
            except OSError as exc:  # a peer not there yet (ECONNREFUSED on UDP) is not fatal
                self.write_errors += 1
                if self.write_errors in (1, 10, 100, 1000):
                    log.warning("mavlink write failed (%d so far): %s", self.write_errors, exc)

    def command(self, command: int, *params: float, timeout_s: float = 1.5,
                resend_s: float = 0.4) -> CommandResult:
        """Send ``COMMAND_LONG`` and wait for its ``COMMAND_ACK`` (resent every ``resend_s``).

        Raises:
            CommandTimeout: no acknowledgement within ``timeout_s``.
        """
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        event = threading.Event()
        box: list[Message] = []
        with self._lock:
            self._acks[command] = (event, box)
        try:
            deadline = time.monotonic() + timeout_s
            confirmation = 0
            while True:
                self.send("command_long", *self.target, command, confirmation, *values)
                confirmation = min(confirmation + 1, 255)
                left = deadline - time.monotonic()
                if event.wait(max(0.0, min(resend_s, left))):
                    ack = box[0]
                    return CommandResult(command, int(ack.result), self.result_name(int(ack.result)))
                if time.monotonic() >= deadline:
                    raise CommandTimeout(
                        f"no COMMAND_ACK for {self.command_name(command)} within {timeout_s:g} s")
        finally:
            with self._lock:
                if self._acks.get(command, (None,))[0] is event:
                    del self._acks[command]

    def request_interval(self, msg_id: int, rate_hz: float, *, timeout_s: float = 1.5) -> CommandResult:
        """``MAV_CMD_SET_MESSAGE_INTERVAL`` for ``msg_id`` at ``rate_hz``."""
        interval_us = 1e6 / rate_hz if rate_hz > 0 else -1.0
        return self.command(self.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us,
                            timeout_s=timeout_s)

    def result_name(self, result: int) -> str:
        enum = self.mavlink.enums["MAV_RESULT"]
        return enum[result].name if result in enum else f"MAV_RESULT {result}"

    def command_name(self, command: int) -> str:
        enum = self.mavlink.enums["MAV_CMD"]
        return enum[command].name if command in enum else f"MAV_CMD {command}"

    # ------------------------------------------------------------------ life
    def acquire(self) -> MavlinkLink:
        with self._lock:
            self._users += 1
        return self

    def close(self) -> None:
        """Release one user; the last one stops the threads and closes the socket."""
        with self._lock:
            self._users -= 1
            if self._users > 0:
                return
        _forget(self)
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1.0)
        with self._send_lock, contextlib.suppress(OSError):
            self._conn.close()

    @property
    def closed(self) -> bool:
        return self._stop.is_set()

    # ------------------------------------------------------------------ threads
    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.05)
            except (OSError, ValueError) as exc:  # a closed socket at shutdown, or garbage
                if self._stop.is_set():
                    return
                log.debug("mavlink read: %s", exc)
                time.sleep(0.01)
                continue
            if msg is None:
                continue
            msg_type = msg.get_type()
            if msg_type == "BAD_DATA":
                continue
            if not self._accept_any and msg.get_srcSystem() != self.target[0]:
                continue
            now = time.monotonic()
            with self._lock:
                self._latest[msg_type] = (msg, now)
                self._counts[msg_type] = self._counts.get(msg_type, 0) + 1
                waiter = self._acks.get(int(msg.command)) if msg_type == "COMMAND_ACK" else None
                listeners = list(self._listeners)
            if waiter is not None and not waiter[0].is_set():
                waiter[1].append(msg)
                waiter[0].set()
            for callback in listeners:
                try:
                    callback(msg)
                except Exception:  # a listener's bug must not stop the reader
                    log.exception("mavlink listener failed on %s", msg_type)

    def _heartbeat_loop(self) -> None:
        mav = self.mavlink
        while not self._stop.is_set():
            self.send("heartbeat", self._heartbeat_type, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                      mav.MAV_STATE_ACTIVE)
            if self._stop.wait(min(self._heartbeat_period_s, 3600.0)):
                return


_POOL: dict[str, MavlinkLink] = {}
_POOL_LOCK = threading.Lock()


def open_link(connection: str, **options: Any) -> MavlinkLink:
    """The shared link for ``connection`` (opened with ``options`` by its first user).

    Call ``close()`` once per ``open_link``.
    """
    with _POOL_LOCK:
        link = _POOL.get(connection)
        if link is not None and not link.closed:
            return link.acquire()
        link = MavlinkLink(connection, **options)
        _POOL[connection] = link
        return link


def _forget(link: MavlinkLink) -> None:
    with _POOL_LOCK:
        if _POOL.get(link.connection) is link:
            del _POOL[link.connection]


__all__ = ["CommandResult", "CommandTimeout", "MavlinkLink", "mavutil", "open_link"]
