"""The two bounded one-way channels between the processes; neither side ever waits on the other.

``Outbox`` (loop -> API): replies and start-up messages go first and are never dropped (there is
at most one per request); the stream (telemetry, status, frame notices) is a ``deque`` of the
newest ``STREAM_KEEP`` messages, so an API that is frozen or flooded loses old messages instead of
holding up the loop. ``Mailbox`` (API -> loop): a bounded queue of requests; when the loop does not
take them (stuck, or gone) a full queue refuses at once (``LoopUnavailable``) instead of blocking a
request handler. One thread per box does the blocking pipe writes.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from collections import deque
from multiprocessing.connection import Connection
from typing import Any

from usvdash.operator import LoopUnavailable

log = logging.getLogger(__name__)

STREAM_KEEP = 64
MAILBOX_SIZE = 256


class Outbox:
    """The loop's sending side of ``conn``."""

    def __init__(self, conn: Connection, keep: int = STREAM_KEEP) -> None:
        self._conn = conn
        self._first: deque[Any] = deque()
        self._stream: deque[Any] = deque(maxlen=keep)
        self._cond = threading.Condition()
        self._closed = False
        self.dropped = 0
        self.broken = False
        """The API's end is gone (its process died): nothing more is sent."""
        self._thread = threading.Thread(target=self._run, name="usvdash-loop-outbox", daemon=True)
        self._thread.start()

    def send_now(self, message: Any) -> None:
        """A reply or a start-up message: sent before any stream message, never dropped."""
        with self._cond:
            self._first.append(message)
            self._cond.notify()

    def stream(self, message: Any) -> None:
        """A stream message: the oldest waiting one is dropped when ``keep`` are waiting."""
        with self._cond:
            if len(self._stream) == self._stream.maxlen:
                self.dropped += 1
            self._stream.append(message)
            self._cond.notify()

    def close(self, timeout_s: float = 0.2) -> None:
        """Send what is first in line (a last reply), then stop; bounded by ``timeout_s``."""
        with self._cond:
            self._closed = True
            self._stream.clear()
            self._cond.notify()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._first and not self._stream and not self._closed:
                    self._cond.wait()
                if self._first:
                    message = self._first.popleft()
                elif self._stream:
                    message = self._stream.popleft()
                else:
                    return
            try:
                self._conn.send(message)
            except (OSError, EOFError, ValueError):  # the API's end is closed
                self.broken = True
                return


class Mailbox:
    """The API's sending side of ``conn``: ``put`` never blocks."""

    def __init__(self, conn: Connection, size: int = MAILBOX_SIZE) -> None:
        self._conn = conn
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=size)
        self.broken = False
        self._thread = threading.Thread(target=self._run, name="usvdash-loop-mailbox", daemon=True)
        self._thread.start()

    def put(self, message: Any) -> None:
        """Queue ``message`` for the loop.

        Raises:
            LoopUnavailable: the loop's end is closed, or it has not taken ``size`` messages.
        """
        if self.broken:
            raise LoopUnavailable("the control loop process is gone: it takes no commands")
        try:
            self._queue.put_nowait(message)
        except queue.Full:
            raise LoopUnavailable(f"the control loop is not taking commands ({self._queue.maxsize} waiting);"
                                  " try again, or restart usvdash serve if it stays so") from None

    def close(self) -> None:
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(None)

    def _run(self) -> None:
        while True:
            message = self._queue.get()
            if message is None:
                return
            try:
                self._conn.send(message)
            except (OSError, EOFError, ValueError):
                self.broken = True
                return
