"""A real ``usvdash serve`` in a child process on 127.0.0.1, for the bench scripts that need one.

The child gets two known tokens through the environment (``OPERATOR_TOKEN``, ``VIEWER_TOKEN``)
plus any settings the script passes; ``start_server`` returns once ``/api/health`` answers, or
exits with the end of the server's log.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import httpx

OPERATOR_TOKEN, VIEWER_TOKEN = "bench-op-token", "bench-view-token"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(
    port: int, log_path: Path, *, env: Mapping[str, str] | None = None, args: Sequence[str] = (),
    timeout_s: float = 60.0, host: str = "127.0.0.1",
) -> subprocess.Popen[bytes]:
    """``usvdash serve --host HOST --port PORT ARGS`` with ``env`` added; waits until it answers.
    ``host`` other than loopback: an address of a namespace link the script made (never 0.0.0.0)."""
    # A figure of the page or the link is not a recording's: serve records nothing here unless
    # ``env`` asks (it would write ~20 MB a minute into the working folder).
    child_env = {**os.environ, "USVDASH_API__OPERATOR_TOKENS": json.dumps([OPERATOR_TOKEN]),
                 "USVDASH_API__VIEWER_TOKENS": json.dumps([VIEWER_TOKEN]), "USVDASH_RECORDING__ENABLED": "false",
                 **(env or {})}
    cmd = [sys.executable, "-m", "usvdash", "serve", "--host", host, "--port", str(port), *args]
    with log_path.open("wb") as log:  # the child keeps its own copy of the descriptor
        proc = subprocess.Popen(cmd, env=child_env, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"usvdash serve exited ({proc.returncode}):\n{log_path.read_text()[-3000:]}")
        try:
            if httpx.get(f"http://{host}:{port}/api/health", timeout=2).status_code == 200:
                return proc
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    proc.terminate()
    raise SystemExit(f"usvdash serve not up after {timeout_s:.0f} s:\n{log_path.read_text()[-3000:]}")


def stop_server(proc: subprocess.Popen[bytes], timeout_s: float = 15.0) -> None:
    """SIGTERM (serve's bounded stop), then SIGKILL if it has not exited within ``timeout_s``."""
    proc.terminate()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=timeout_s)
    if proc.poll() is None:
        proc.kill()
