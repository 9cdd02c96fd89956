"""uvicorn's server with a stop bounded by construction, for ``usvdash serve`` and ``usvdash replay``.

uvicorn alone waits without limit for WebSocket handlers after the first Ctrl-C, and a second
Ctrl-C skips the app's shutdown (no zero thrust, no finished recording) and ends in a
``CancelledError`` traceback. Here a stop takes, one after the other and each bounded:

1. every socket handler ended (``Connections.stop``: bodies cancelled, close frames 1001),
   at most ``SOCKETS_TIMEOUT_S``;
2. uvicorn's own shutdown with ``timeout_graceful_shutdown`` (what is left is cancelled);
3. the app's lifespan shutdown: the loop's stop (thrust zeroed first, threads joined against one
   deadline, the recording finished; ``usvdash.live.LiveLoop.stop``). A loop in its own process
   (``usvdash serve``) is told to stop before step 1 and does it meanwhile, within its own bound
   (``usvdash.loopproc.client.LOOP_STOP_S``); step 3 then waits for its exit.

A second Ctrl-C (or SIGTERM) while stopping is only acknowledged: the stop is already bounded.
Then ``exit_now``: the interpreter's own teardown of OpenCV, onnxruntime, SciPy and the rest took
1.5-2 s on a loaded 2-core machine after everything was already stopped and written.
"""

from __future__ import annotations

import os
import signal
from types import FrameType
from typing import Any

import uvicorn

SOCKETS_TIMEOUT_S = 0.4
GRACEFUL_TIMEOUT_S = 1
"""uvicorn's ``timeout_graceful_shutdown`` (whole seconds): a backstop, the sockets are gone by then."""


class BoundedServer(uvicorn.Server):
    """A ``uvicorn.Server`` whose stop ends every socket first and ignores repeated signals."""

    def __init__(self, config: uvicorn.Config, app: Any) -> None:
        super().__init__(config)
        self._app = app

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        # Not recorded in uvicorn's _captured_signals: nothing is re-raised after the stop, so the
        # command returns 0 for the Ctrl-C or SIGTERM it was asked to stop on.
        if self.should_exit:
            os.write(2, b"usvdash: already stopping (zero thrust, closing the recording)\n")
            return
        if sig in (signal.SIGINT, signal.SIGTERM):
            os.write(2, b"usvdash: stopping\n")
        self.should_exit = True

    async def shutdown(self, sockets: Any = None) -> None:
        loop = getattr(self._app.state, "loop", None)
        begin_stop = getattr(loop, "begin_stop", None)
        if begin_stop is not None:  # a loop process: it stops (thrust zeroed) while the sockets close
            begin_stop()
        connections = getattr(self._app.state, "connections", None)
        if connections is not None:
            await connections.stop(SOCKETS_TIMEOUT_S)
        await super().shutdown(sockets)


def bounded_config(app: Any, **options: Any) -> uvicorn.Config:
    """``uvicorn.Config`` with the graceful-shutdown backstop set."""
    return uvicorn.Config(app, timeout_graceful_shutdown=GRACEFUL_TIMEOUT_S, **options)


