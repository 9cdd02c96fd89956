"""One MAVLink connection, shared by everything that names the same connection string.

A reader thread keeps the latest message of each type with its arrival time (monotonic
seconds), so a reader asks "what is the newest ATTITUDE and how old is it" and never blocks; a
heartbeat thread announces us at ``heartbeat_hz`` (a ground station: system 255, 1 Hz;
REFERENCE.md 6); ``command`` sends a ``COMMAND_LONG`` and waits for its ``COMMAND_ACK``,
resending (with ``confirmation`` counting up, as the protocol asks) until ``timeout_s`` runs out.

``open_link`` returns the one link for a connection string, counting its users: the navigation
source and the actuator of one boat share a socket (a UDP port can be bound once), and the
socket closes when the last user closes.

A TCP or serial autopilot may not be there yet, and may go away (a reboot, SITL restarted): the
reader thread (re)connects with a growing pause (``RECONNECT_S``, at most 2 s, never a busy
loop) and counts each new connection in ``generation``, so stream requests are made again.
It also keeps what the safety checks need: how long the link has been silent and its usual gap
between messages, the arrival times of each type (``received_hz``), and the autopilot's
``STATUSTEXT`` lines (chunks joined), which carry the reasons for a refused arming.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from usvdash.errors import ConfigError

log = logging.getLogger(__name__)

Message = Any
"""A pymavlink message object (``msg.get_type()``, its fields as attributes)."""

RECONNECT_S = (0.2, 0.5, 1.0, 2.0)
"""Pauses between (re)connection attempts of a TCP or serial link: growing, then 2 s each."""
ARRIVALS_KEPT = 256
"""Arrival times kept per message type (``received_hz`` looks back at most this many)."""


def reconnects(connection: str) -> bool:
    """Whether the link outlives its peer: TCP clients and serial devices reconnect; UDP needs not."""
    return connection.startswith("tcp:") or not connection.startswith(("udp", "tcpin:"))


@dataclass(frozen=True)
class StatusText:
    """One ``STATUSTEXT`` from the autopilot: arrival time (monotonic s), MAV_SEVERITY, text."""

    t_mono_s: float
    severity: int
    text: str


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
        self._open_args = {"baud": baud, "source_system": source_system,
                           "source_component": source_component}
        self.reconnects = reconnects(connection)
        self.generation = 0
        self.connect_attempts = 0
        """How many times the link has (re)connected: a new connection needs new requests."""
        self._conn: Any = None
        self._eof = threading.Event()
        self.connect_error: str | None = None
        try:
            self._connect()
        except (OSError, ValueError) as exc:
            if isinstance(exc, ValueError) or not self.reconnects:
                raise ConfigError(f"mavlink: cannot open '{connection}': {exc}") from exc
            self.connect_error = str(exc)
            log.warning("mavlink: '%s' not there yet (%s); retrying every %g s at most",
                        connection, exc, RECONNECT_S[-1])
        self._send_lock = threading.Lock()
        self._lock = threading.Lock()
        self._latest: dict[str, tuple[Message, float]] = {}
        self._counts: dict[str, int] = {}
        self._arrivals: dict[str, deque[float]] = {}
        self._texts: deque[StatusText] = deque(maxlen=50)
        self._chunks: dict[int, list[str]] = {}
        self.last_rx_s = -math.inf
        self.typical_gap_s = math.inf
        """A running mean of the gaps between messages (any type), from arrivals only."""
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

    def received_hz(self, msg_type: str, *, window_s: float = 3.0,
                    now_mono_s: float | None = None) -> float:
        """Messages per second of ``msg_type`` over the last ``window_s``.

        With ``now_mono_s`` None the window ends at the newest arrival, so the rate a stream had
        does not fall while the link is silent (a staleness limit built on it must not grow in
        the very gap it is there to catch); with a time, it ends there (is it flowing now?).
        """
        with self._lock:
            times = list(self._arrivals.get(msg_type, ()))
        if not times:
            return 0.0
        end = times[-1] if now_mono_s is None else now_mono_s
        inside = [t for t in times if end - window_s <= t <= end]
        if now_mono_s is not None:
            return len(inside) / window_s
        if len(inside) < 2:
            return 0.0
        return (len(inside) - 1) / max(inside[-1] - inside[0], 1e-6)

    def silence_s(self, now_mono_s: float | None = None) -> float:
        """Seconds since the last message of any kind (inf before the first)."""
        now = time.monotonic() if now_mono_s is None else now_mono_s
        return max(0.0, now - self.last_rx_s)

    def status_texts(self, since_mono_s: float = -math.inf) -> list[StatusText]:
        """The autopilot's ``STATUSTEXT`` lines that arrived after ``since_mono_s``, oldest first."""
        with self._lock:
            return [t for t in self._texts if t.t_mono_s > since_mono_s]

    @property
    def connected(self) -> bool:
        return self._conn is not None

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
            conn = self._conn
            if conn is None:  # not connected (yet, or again): nothing to write to
                self.write_errors += 1
                return
            try:
                getattr(conn.mav, f"{name}_send")(*args, **kwargs)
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

    def read_param(self, name: str, *, timeout_s: float = 1.5, tries: int = 3) -> float | None:
        """One parameter's value (``PARAM_REQUEST_READ`` -> ``PARAM_VALUE``), or None unanswered."""
        event = threading.Event()
        box: list[float] = []

        def _match(msg: Message) -> None:
            if msg.get_type() == "PARAM_VALUE" and param_id(msg) == name and not box:
                box.append(float(msg.param_value))
                event.set()

        self.add_listener(_match)
        try:
            for _ in range(tries):
                self.send("param_request_read", *self.target, name.encode(), -1)
                if event.wait(timeout_s):
                    return box[0]
            return None
        finally:
            self.remove_listener(_match)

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
        with self._send_lock:
            self._drop_conn()

    @property
    def closed(self) -> bool:
        return self._stop.is_set()

    # ------------------------------------------------------------------ threads
    def _connect(self) -> None:
        """Open the connection (one attempt: pymavlink's own retries would sleep and print)."""
        self.connect_attempts += 1
        conn = mavutil().mavlink_connection(self.connection, dialect="ardupilotmega", retries=0,
                                            **self._open_args)
        if self.connection.startswith("tcp:"):
            # pymavlink prints and returns b"" on EOF, forever: flag it and reconnect instead
            conn.handle_eof = conn.handle_disconnect = self._eof.set
        self._eof.clear()
        self._conn = conn
        self.generation += 1
        self.connect_error = None

    def _drop_conn(self) -> None:
        conn, self._conn = self._conn, None
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.close()

    def _reconnect(self) -> None:
        """Until connected or stopped: one attempt, then a growing pause (never a busy loop)."""
        attempt = 0
        while not self._stop.is_set():
            try:
                with self._send_lock:
                    self._connect()
                log.info("mavlink: connected to '%s' (connection %d)", self.connection,
                         self.generation)
                return
            except (OSError, ValueError) as exc:
                if self.connect_error != str(exc):
                    log.warning("mavlink: '%s': %s; retrying", self.connection, exc)
                self.connect_error = str(exc)
            self._stop.wait(RECONNECT_S[min(attempt, len(RECONNECT_S) - 1)])
            attempt += 1

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            conn = self._conn
            if conn is None:
                self._reconnect()
                continue
            try:
                msg = conn.recv_match(blocking=True, timeout=0.05)
            except (OSError, ValueError) as exc:  # a closed socket at shutdown, or garbage
                if self._stop.is_set():
                    return
                log.debug("mavlink read: %s", exc)
                if self.reconnects and isinstance(exc, OSError):
                    self._eof.set()
                else:
                    time.sleep(0.01)
            if self._eof.is_set():
                log.warning("mavlink: '%s' closed by the autopilot; reconnecting", self.connection)
                with self._send_lock:
                    self._drop_conn()
                self._stop.wait(RECONNECT_S[0])
                continue
            if msg is None:
                continue
            self._keep(msg)

    def _keep(self, msg: Message) -> None:
        msg_type = msg.get_type()
        if msg_type == "BAD_DATA":
            return
        if not self._accept_any and msg.get_srcSystem() != self.target[0]:
            return
        now = time.monotonic()
        with self._lock:
            if math.isfinite(self.last_rx_s):
                gap = now - self.last_rx_s
                self.typical_gap_s = gap if not math.isfinite(self.typical_gap_s) else (
                    0.95 * self.typical_gap_s + 0.05 * gap)
            self.last_rx_s = now
            self._latest[msg_type] = (msg, now)
            self._counts[msg_type] = self._counts.get(msg_type, 0) + 1
            self._arrivals.setdefault(msg_type, deque(maxlen=ARRIVALS_KEPT)).append(now)
            if msg_type == "STATUSTEXT":
                self._status_text(msg, now)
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

    def _status_text(self, msg: Message, now: float) -> None:
        """Keep one line; a long one comes in 50-character chunks sharing a non-zero ``id``."""
        text = str(msg.text).rstrip("\x00")
        text_id = int(getattr(msg, "id", 0) or 0)
        if text_id:
            parts = self._chunks.setdefault(text_id, [])
            parts.append(text)
            if len(text) >= 50 and len(parts) < 8:  # more chunks follow
                return
            text = "".join(self._chunks.pop(text_id))
        self._texts.append(StatusText(now, int(msg.severity), text))

    def _heartbeat_loop(self) -> None:
        mav = self.mavlink
        while not self._stop.is_set():
            self.send("heartbeat", self._heartbeat_type, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                      mav.MAV_STATE_ACTIVE)
            if self._stop.wait(min(self._heartbeat_period_s, 3600.0)):
                return


_POOL: dict[str, MavlinkLink] = {}
_POOL_LOCK = threading.Lock()


def param_id(msg: Any) -> str:
    """A PARAM_VALUE's name as text (pymavlink gives bytes or str, NUL-padded)."""
    pid = msg.param_id
    return (pid.decode(errors="replace") if isinstance(pid, bytes) else str(pid)).rstrip("\x00")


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


__all__ = ["CommandResult", "CommandTimeout", "MavlinkLink", "StatusText", "mavutil", "open_link"]
