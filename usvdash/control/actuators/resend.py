"""A command resender with an expiry: the watchdog under every hardware actuator.

Motor controllers (VESC) and autopilots (ArduPilot RC override) stop on their own when commands
stop coming, so the last command must be repeated at a steady rate; and a control loop that
hangs must not keep old thrust alive, so a command older than ``expiry_s`` becomes ``zero``.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Generic, TypeVar

log = logging.getLogger(__name__)

C = TypeVar("C")


class CommandResender(Generic[C]):
    """Calls ``write(command)`` at ``rate_hz`` from its own thread.

    Args:
        write: sends one command to the hardware; exceptions are the caller's to catch.
        zero: the safe command (zero thrust).
        rate_hz: resend rate.
        expiry_s: a command not renewed by ``set`` for this long is replaced by ``zero``.
        name: the thread's name.
    """

    def __init__(
        self, write: Callable[[C], None], zero: C, rate_hz: float, expiry_s: float, name: str
    ) -> None:
        self._write, self.zero = write, zero
        self._period_s, self.expiry_s = 1.0 / rate_hz, expiry_s
        self._lock = threading.Lock()  # guards the command
        self._write_lock = threading.Lock()  # one write at a time (thread vs. stop_now)
        self._command: C = zero
        self._set_at_s = -math.inf
        self._expired_logged = True
        self.write_errors = 0
        self._last_error_log_s = -math.inf
        self._stop = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def set(self, command: C) -> None:
        with self._lock:
            self._command, self._set_at_s = command, time.monotonic()
            self._expired_logged = False

    def current(self) -> C:
        """What is being sent now (``zero`` once expired)."""
        with self._lock:
            return self._live(time.monotonic())

    def stop_now(self) -> None:
        """Send ``zero`` immediately and keep sending it until the next ``set``."""
        with self._lock:
            self._command, self._set_at_s = self.zero, -math.inf
            self._expired_logged = True  # an explicit stop is not an expiry
        self._send(self.zero)

    def close(self) -> None:
        """Stop the thread after one last ``zero``; later calls do nothing."""
        if self._closed:
            return
        self._stop.set()
        self._thread.join(1.0)
        self.stop_now()
        with self._write_lock:
            self._closed = True

    def _live(self, now_s: float) -> C:
        return self.zero if now_s - self._set_at_s > self.expiry_s else self._command

    def _send(self, command: C) -> None:
        """Write, counting and logging (at most once a second) failures instead of dying:
        a flaky link must not end the resend thread."""
        with self._write_lock:
            if self._closed:
                return
            try:
                self._write(command)
            except Exception as exc:
                self.write_errors += 1
                now = time.monotonic()
                if now - self._last_error_log_s > 1.0:
                    self._last_error_log_s = now
                    log.warning("actuator write failed (%d so far): %s", self.write_errors, exc)

    def _run(self) -> None:
        next_s = time.monotonic()
        while not self._stop.wait(max(0.0, next_s - time.monotonic())):
            now = time.monotonic()
            with self._lock:
                command = self._live(now)
                if command is self.zero and not self._expired_logged:
                    self._expired_logged = True
                    log.warning("no thrust command for %.2f s: sending zero", self.expiry_s)
            self._send(command)
            next_s += self._period_s
            if next_s < now:  # fell behind (suspended): do not burst to catch up
                next_s = now + self._period_s
