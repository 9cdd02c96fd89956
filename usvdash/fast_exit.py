"""Ending a process without the interpreter's teardown (seconds of library finalisers).

The API process and the loop process end this way once everything that matters has been joined.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
from typing import NoReturn


def exit_now(code: int) -> NoReturn:
    """Flush the logs and stdio, save coverage.py's data when it measures this process (``make
    coverage``: ``os._exit`` skips its own save), then end with ``code``.

    A second Ctrl-C or SIGTERM from here on is ignored: the stop is done, and it must not turn the
    exit code into the signal's.
    """
    with contextlib.suppress(ValueError):  # ValueError: not the main thread (it keeps its handlers)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    logging.shutdown()
    coverage = sys.modules.get("coverage")
    current = getattr(getattr(coverage, "Coverage", None), "current", None)
    measuring = current() if callable(current) else None
    if measuring is not None:
        measuring.stop()
        measuring.save()
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    os._exit(code)
