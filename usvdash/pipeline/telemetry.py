"""A latest-value publish/subscribe bus: every stage publishes, the API, recorder and 3D view read.

Why latest-value and not a queue: a viewer that falls behind must skip values, never make the
live loop wait or grow a backlog (ARCHITECTURE.md, issue 4: "viewers never slow the loop").
``publish`` only stores the value under a lock and schedules wake-ups, so it costs microseconds
whatever the subscribers do:

- ``latest(topic)`` / ``version(topic)``: poll from any thread;
- ``@bus.on(topic)``: a callback run on the bus's own dispatcher thread with the newest value
  (a slow callback coalesces values; an exception is logged and the callback stays registered);
- ``async for v in bus.stream(topic)``: asyncio consumers; publishers in other threads wake them
  through ``loop.call_soon_threadsafe``.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

log = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[[Any], Any])


@dataclass(eq=False)
class _Waiter:
    """One asyncio stream's wake-up: an Event set on its own loop, at most one pending set."""

    loop: asyncio.AbstractEventLoop
    event: asyncio.Event
    pending: bool = False

    def wake(self) -> bool:
        """Schedule ``event.set`` on the consumer's loop; False when that loop has closed."""
        if self.pending:
            return True
        self.pending = True
        try:
            self.loop.call_soon_threadsafe(self.event.set)
        except RuntimeError:  # loop closed: the consumer is gone
            return False
        return True


@dataclass(eq=False)
class _Dispatcher:
    """Runs callbacks off the publisher's thread; keeps only the newest dirty topics."""

    bus: TelemetryBus
    dirty: dict[str, None] = field(default_factory=dict)  # insertion-ordered set
    cond: threading.Condition = field(default_factory=threading.Condition)
    stop: bool = False
    thread: threading.Thread | None = None

    def start(self) -> None:
        self.thread = threading.Thread(target=self._run, name="telemetry-callbacks", daemon=True)
        self.thread.start()

    def mark(self, topic: str) -> None:
        with self.cond:
            self.dirty[topic] = None
            self.cond.notify()

    def close(self, timeout_s: float = 1.0) -> None:
        with self.cond:
            self.stop = True
            self.cond.notify()
        if self.thread is not None and self.thread is not threading.current_thread():
            self.thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self.cond:
                while not self.dirty and not self.stop:
                    self.cond.wait()
                if self.stop:
                    return
                topic = next(iter(self.dirty))
                del self.dirty[topic]
            self.bus._run_callbacks(topic)


class TelemetryBus:
    """Thread-safe latest-value store per topic with callbacks and asyncio streams."""

    def __init__(
        self,
        *,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], Awaitable[object]] = asyncio.sleep,
    ) -> None:
        """An empty bus; ``clock`` and ``sleep`` time the rate cap of ``stream``.

        Args:
            clock: monotonic seconds (tests inject a fake clock).
            sleep: the asyncio wait, in seconds of ``clock``.
        """
        self._clock = clock
        self._sleep = sleep
        self._lock = threading.Lock()
        self._values: dict[str, Any] = {}
        self._versions: dict[str, int] = {}
        self._callbacks: dict[str, list[Callable[[Any], Any]]] = {}
        self._waiters: dict[str, set[_Waiter]] = {}
        self._dispatcher: _Dispatcher | None = None
        self._closed = False
        self.callback_errors = 0

    # ------------------------------------------------------------------ publishing
    def publish(self, topic: str, value: Any) -> None:
        """Store ``value`` as the newest on ``topic``; never blocks on subscribers."""
        with self._lock:
            if self._closed:
                return
            self._values[topic] = value
            self._versions[topic] = self._versions.get(topic, 0) + 1
            waiters = tuple(self._waiters.get(topic, ()))
            dispatcher = self._dispatcher if topic in self._callbacks else None
        for waiter in waiters:
            if not waiter.wake():
                self._remove_waiter(topic, waiter)
        if dispatcher is not None:
            dispatcher.mark(topic)

    # ------------------------------------------------------------------ polling
    def latest(self, topic: str, default: Any = None) -> Any:
        with self._lock:
            return self._values.get(topic, default)

    def version(self, topic: str) -> int:
        """How many times ``topic`` has been published (0: never)."""
        with self._lock:
            return self._versions.get(topic, 0)

    def topics(self) -> list[str]:
        with self._lock:
            return sorted(self._values)

    def snapshot(self) -> dict[str, Any]:
        """The newest value of every topic, copied under the lock."""
        with self._lock:
            return dict(self._values)

    # ------------------------------------------------------------------ callbacks
    def on(self, topic: str) -> Callable[[F], F]:
        """Decorator: call ``fn(value)`` with the newest value after publishes on ``topic``.

        Callbacks run on one dispatcher thread, in registration order; if a callback is slower
        than the publisher, intermediate values are skipped (the newest is always delivered).

        Returns:
            The decorator, which returns the function unchanged (viser style).
        """

        def register(fn: F) -> F:
            with self._lock:
                self._callbacks.setdefault(topic, []).append(fn)
                if self._dispatcher is None and not self._closed:
                    self._dispatcher = _Dispatcher(self)
                    self._dispatcher.start()
            return fn

        return register

    def remove_callback(self, topic: str, fn: Callable[[Any], Any]) -> None:
        with self._lock:
            if fn in self._callbacks.get(topic, []):
                self._callbacks[topic].remove(fn)

    def _run_callbacks(self, topic: str) -> None:
        with self._lock:
            callbacks = tuple(self._callbacks.get(topic, ()))
            value = self._values.get(topic)
        for fn in callbacks:
            try:
                fn(value)
            except Exception:
                self.callback_errors += 1
                log.exception("telemetry callback %r on topic %r raised", fn, topic)

    # ------------------------------------------------------------------ asyncio streams
    async def stream(self, topic: str, min_interval_s: float = 0.0) -> AsyncIterator[Any]:
        """Yield the newest value of ``topic`` each time it changes (the current one first).

        A slow consumer skips values; ``min_interval_s`` caps the rate (e.g. 0.05 for 20 Hz).
        The stream ends when the bus is closed.
        """
        if min_interval_s < 0:
            raise ValueError(f"min_interval_s must be >= 0, got {min_interval_s!r}")
        waiter = _Waiter(asyncio.get_running_loop(), asyncio.Event())
        with self._lock:
            self._waiters.setdefault(topic, set()).add(waiter)
        seen = 0
        last_yield_s = -float("inf")
        try:
            while True:
                with self._lock:
                    closed = self._closed
                    version = self._versions.get(topic, 0)
                    value = self._values.get(topic)
                if closed:
                    return
                if version > seen:
                    wait_s = last_yield_s + min_interval_s - self._clock()
                    if wait_s > 0:
                        await self._sleep(wait_s)
                        continue  # re-read: a newer value may have come meanwhile
                    seen = version
                    last_yield_s = self._clock()
                    yield value
                    continue
                await waiter.event.wait()
                waiter.event.clear()
                waiter.pending = False
        finally:
            self._remove_waiter(topic, waiter)

    def _remove_waiter(self, topic: str, waiter: _Waiter) -> None:
        with self._lock:
            self._waiters.get(topic, set()).discard(waiter)

    # ------------------------------------------------------------------ shutdown
    def close(self) -> None:
        """Stop the dispatcher and end every stream; later publishes are ignored."""
        with self._lock:
            self._closed = True
            dispatcher, self._dispatcher = self._dispatcher, None
            waiters = [w for ws in self._waiters.values() for w in ws]
        for waiter in waiters:
            waiter.pending = False
            waiter.wake()
        if dispatcher is not None:
            dispatcher.close()
