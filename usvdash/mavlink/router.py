"""A MAVLink router for the companion computer: autopilot, usvdash and QGroundControl on one bus.

QGroundControl makes a vehicle only from a heartbeat of component 1 (the autopilot) and sends
camera commands on that vehicle's link only, so usvdash's camera (component 100 on the
autopilot's system id) must reach the station over the same link as the autopilot. The router
joins endpoints (pymavlink connection strings: the autopilot's serial port or TCP, the ground
station's UDP, one ``udpin:127.0.0.1:N`` per local client) and relays every message, its bytes
unchanged (sequence numbers and signatures intact), by MAVLink's routing rules: a message
addressed to a system (and component) goes only to the endpoints it was heard on, and to all
while it was never heard; every other message goes to every endpoint but its own.

Run it with ``python -m usvdash.mavlink.router ENDPOINT ENDPOINT [...]`` (docs/hardware.md,
"A MAVLink router on the companion"). Frames outside the ardupilotmega dialect (which includes
common) cannot be parsed here and are dropped (``Endpoint.dropped`` counts them).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from usvdash.errors import ConfigError
from usvdash.mavlink.link import RECONNECT_S, mavutil, reconnects

log = logging.getLogger(__name__)


class Endpoint:
    """One side of the router: a pymavlink connection read by its own thread.

    A TCP client or serial endpoint reconnects after EOF with pauses growing to 2 s (the
    autopilot may boot after the router); a UDP one needs not.
    """

    def __init__(self, connection: str, *, baud: int = 115200) -> None:
        self.connection = connection
        self.baud = baud
        self.reconnects = reconnects(connection)
        self.received = 0
        self.sent = 0
        self.dropped = 0
        """Frames read but not parsed (another dialect, corrupt bytes)."""
        self.heard: set[tuple[int, int]] = set()
        """(system, component) pairs whose messages arrived here."""
        self._conn: Any = None
        self._tries = 0
        self._eof = threading.Event()
        self._write_lock = threading.Lock()
        try:
            self._connect()
        except (OSError, ValueError) as exc:
            if isinstance(exc, ValueError) or not self.reconnects:
                raise ConfigError(f"router endpoint '{connection}': cannot open it: {exc}") from exc
            log.warning("router: '%s' not there yet (%s); retrying", connection, exc)

    def _connect(self) -> None:
        conn = mavutil().mavlink_connection(self.connection, dialect="ardupilotmega", retries=0,
                                            baud=self.baud, source_system=255, source_component=0)
        if self.connection.startswith("tcp:"):
            conn.handle_eof = conn.handle_disconnect = self._eof.set
        self._eof.clear()
        self._conn = conn

    def read(self, stop: threading.Event) -> Any:
        """The next message (None after 50 ms without one); reconnects a dropped TCP/serial link."""
        conn = self._conn
        if conn is None or self._eof.is_set():
            self._drop()
            stop.wait(RECONNECT_S[min(self._tries, len(RECONNECT_S) - 1)])  # never a busy loop
            self._tries += 1
            with contextlib.suppress(OSError, ValueError):
                self._connect()
                self._tries = 0
                log.info("router: '%s' connected", self.connection)
            return None
        try:
            return conn.recv_match(blocking=True, timeout=0.05)
        except (OSError, ValueError):
            if self.reconnects:
                self._eof.set()
            return None

    def write(self, frame: bytes) -> None:
        with self._write_lock:
            conn = self._conn
            if conn is None:
                return
            try:
                conn.write(frame)
                self.sent += 1
            except OSError:  # a UDP peer not there yet, a TCP peer gone: the reader reconnects
                if self.reconnects:
                    self._eof.set()

    def _drop(self) -> None:
        with self._write_lock:
            conn, self._conn = self._conn, None
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.close()

    def close(self) -> None:
        self._drop()


class MavlinkRouter:
    """Relays MAVLink between ``endpoints`` (at least two) until ``close()``.

    Args:
        endpoints: pymavlink connection strings, e.g. ``tcp:127.0.0.1:5760`` or ``/dev/ttyAMA0``
            (the autopilot), ``udpout:192.168.1.5:14550`` (QGroundControl),
            ``udpin:127.0.0.1:14601`` (usvdash's camera, one local client per endpoint).
        baud: for serial endpoints.
    """

    def __init__(self, endpoints: Sequence[str], *, baud: int = 115200) -> None:
        if len(endpoints) < 2:
            raise ConfigError(f"router: needs at least two endpoints, got {list(endpoints)!r}")
        if len(set(endpoints)) != len(endpoints):
            raise ConfigError(f"router: an endpoint is given twice in {list(endpoints)!r}")
        self.endpoints: list[Endpoint] = []
        try:
            for connection in endpoints:
                self.endpoints.append(Endpoint(connection, baud=baud))
        except ConfigError:
            self.close()
            raise
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._relay, args=(e,), daemon=True,
                                          name=f"mavlink-router-{i}")
                         for i, e in enumerate(self.endpoints)]
        for t in self._threads:
            t.start()

    def destinations(self, source: Endpoint, msg: Any) -> list[Endpoint]:
        """Where ``msg`` from ``source`` goes: MAVLink's routing rules (module docstring)."""
        others = [e for e in self.endpoints if e is not source]
        system = int(getattr(msg, "target_system", 0) or 0)
        if system == 0:
            return others
        component = int(getattr(msg, "target_component", 0) or 0)
        if component:
            exact = [e for e in others if (system, component) in e.heard]
            if exact:
                return exact
        by_system = [e for e in others if any(s == system for s, _ in e.heard)]
        return by_system or others

    def _relay(self, source: Endpoint) -> None:
        while not self._stop.is_set():
            msg = source.read(self._stop)
            if msg is None:
                continue
            if msg.get_type() == "BAD_DATA":
                source.dropped += 1
                continue
            source.received += 1
            source.heard.add((msg.get_srcSystem(), msg.get_srcComponent()))
            frame = bytes(msg.get_msgbuf())
            for dest in self.destinations(source, msg):
                dest.write(frame)

    def close(self) -> None:
        """Stop relaying and close every endpoint."""
        stop = getattr(self, "_stop", None)
        if stop is not None:
            stop.set()
            for t in self._threads:
                t.join(timeout=1.0)
        for e in self.endpoints:
            e.close()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m usvdash.mavlink.router ENDPOINT ENDPOINT [...] [--baud N]``: relay until Ctrl-C."""
    parser = argparse.ArgumentParser(
        prog="python -m usvdash.mavlink.router",
        description="Relay MAVLink between the autopilot, usvdash's components and the ground station.")
    parser.add_argument("endpoints", nargs="+", metavar="ENDPOINT",
                        help="pymavlink connection strings (at least two), e.g. /dev/ttyAMA0 "
                             "udpout:192.168.1.5:14550 udpin:127.0.0.1:14601")
    parser.add_argument("--baud", type=int, default=115200, help="serial endpoints' baud rate")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        router = MavlinkRouter(args.endpoints, baud=args.baud)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    log.info("router: relaying between %s", ", ".join(args.endpoints))
    while not done.wait(1.0):
        pass
    router.close()
    return 0


__all__ = ["Endpoint", "MavlinkRouter", "main"]

if __name__ == "__main__":
    sys.exit(main())
