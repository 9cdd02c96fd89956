"""A MAVLink endpoint that drops and delays packets, both ways (the fake autopilot's radio).

Outgoing messages are packed at once and written ``latency_s`` later by a sender thread;
incoming ones are held ``latency_s`` before ``poll`` hands them out. Each direction drops a
packet with probability ``loss`` (a seeded generator), and ``silent`` drops everything: the
link goes quiet, as a radio out of range.
"""

from __future__ import annotations

import heapq
import random
import threading
import time
from typing import Any

from usvdash.mavlink.link import mavutil


class LossyEndpoint:
    """pymavlink ``udpin`` endpoint with loss and latency.

    Args:
        connection: where to listen ("udpin:127.0.0.1:14550"; port 0 picks a free one).
        loss: probability of dropping each packet, each direction (0..1).
        latency_s: one-way delay added each direction.
        seed: the drop generator's seed.
        source_system, source_component: our ids (1/1: an autopilot).
    """

    def __init__(self, connection: str, *, loss: float = 0.0, latency_s: float = 0.0,
                 seed: int = 0, source_system: int = 1, source_component: int = 1) -> None:
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {loss}")
        if not latency_s >= 0.0:
            raise ValueError(f"latency_s must be >= 0, got {latency_s}")
        mu = mavutil()
        self.mavlink = mu.mavlink
        self.conn: Any = mu.mavlink_connection(connection, source_system=source_system,
                                               source_component=source_component,
                                               dialect="ardupilotmega")
        self.loss, self.latency_s, self.silent = loss, latency_s, False
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._out: list[tuple[float, int, bytes]] = []
        self._in: list[tuple[float, int, Any]] = []
        self._seq = 0
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.sent = self.dropped_out = self.received = self.dropped_in = 0
        self._threads = [threading.Thread(target=self._send_loop, name="fakeap-tx", daemon=True),
                         threading.Thread(target=self._recv_loop, name="fakeap-rx", daemon=True)]
        for t in self._threads:
            t.start()

    @property
    def port(self) -> int:
        return int(self.conn.port.getsockname()[1])

    def _drop(self) -> bool:
        with self._lock:
            return self.silent or (self.loss > 0.0 and self._rng.random() < self.loss)

    def send(self, name: str, *args: Any) -> None:
        """Encode ``<name>`` now; it leaves ``latency_s`` later, unless dropped."""
        with self._lock:
            msg = getattr(self.conn.mav, f"{name}_encode")(*args)
            buf = msg.pack(self.conn.mav)
            self.conn.mav.seq = (self.conn.mav.seq + 1) % 256
        if self._drop():
            self.dropped_out += 1
            return
        with self._lock:
            self._seq += 1
            heapq.heappush(self._out, (time.monotonic() + self.latency_s, self._seq, buf))
        self._wake.set()

    def poll(self) -> list[Any]:
        """The incoming messages whose delay is over."""
        now = time.monotonic()
        out = []
        with self._lock:
            while self._in and self._in[0][0] <= now:
                out.append(heapq.heappop(self._in)[2])
        return out

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        for t in self._threads:
            t.join(timeout=1.0)
        self.conn.close()

    def _send_loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                due = self._out[0][0] if self._out else None
            if due is None:
                self._wake.wait(0.05)
                self._wake.clear()
                continue
            delay = due - time.monotonic()
            if delay > 0:
                self._wake.wait(min(delay, 0.05))
                self._wake.clear()
                continue
            with self._lock:
                _, _, buf = heapq.heappop(self._out)
            try:
                self.conn.write(buf)
                self.sent += 1
            except OSError:
                pass

    def _recv_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                time.sleep(0.01)
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if self._drop():
                self.dropped_in += 1
                continue
            self.received += 1
            with self._lock:
                self._seq += 1
                heapq.heappush(self._in, (time.monotonic() + self.latency_s, self._seq, msg))
