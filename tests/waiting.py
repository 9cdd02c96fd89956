"""Polling with a deadline, for tests that wait on another thread, process or server."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def wait_for(what: str, check: Callable[[], Any], timeout_s: float, every_s: float = 0.05) -> Any:
    """Poll ``check`` until it returns something truthy; fail naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    last: Any = None
    while time.monotonic() < deadline:
        last = check()
        if last:
            return last
        time.sleep(every_s)
    raise AssertionError(f"timed out after {timeout_s:.1f} s waiting for {what} (last: {last!r})")


def until(check: Callable[[], Any], timeout_s: float = 4.0) -> Any:
    """``wait_for`` with a fine poll, for unit tests of links on loopback."""
    return wait_for("the condition", check, timeout_s, every_s=0.01)
