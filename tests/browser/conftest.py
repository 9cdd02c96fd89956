"""Browser test set-up: a real ``usvdash serve`` in a subprocess, Debian's chromium via Playwright.

The server gets fixed tokens through the environment and a port picked by binding to port 0 and
closing (``serve --port 0`` would not tell us the port). The sim runs ``USVDASH_BROWSER_SIM_SPEED``
times faster than the wall clock (default 2) so the 60 s closed-loop check stays short.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
OPERATOR_TOKEN = "op-token"
VIEWER_TOKEN = "view-token"
START_TIMEOUT_S = 60.0
SIM_SPEED = float(os.environ.get("USVDASH_BROWSER_SIM_SPEED", "2"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    """A running ``usvdash serve`` and HTTP clients for both roles (Bearer tokens)."""

    base_url: str
    proc: subprocess.Popen[bytes]
    operator: httpx.Client
    viewer: httpx.Client
    sim_speed: float
    log_path: Path

    def status(self) -> dict[str, Any]:
        r = self.operator.get("/api/status")
        r.raise_for_status()
        return r.json()

    def truth(self) -> dict[str, Any]:
        r = self.operator.get("/api/sim/truth")
        r.raise_for_status()
        return r.json()

    def log_tail(self, n_chars: int = 3000) -> str:
        return self.log_path.read_text(errors="replace")[-n_chars:]

    def settle(self) -> None:
        """Back to a known state between tests: no e-stop, disarmed, no target."""
        self.operator.post("/api/reset", json={"confirm": True})
        self.operator.post("/api/disarm")
        self.operator.delete("/api/target")


def start_server(tmp_dir: Path, sim_speed: float, extra_args: list[str] | None = None) -> Server:
    port = free_port()
    env = dict(os.environ)
    env["USVDASH_API__OPERATOR_TOKENS"] = f'["{OPERATOR_TOKEN}"]'
    env["USVDASH_API__VIEWER_TOKENS"] = f'["{VIEWER_TOKEN}"]'
    log_path = tmp_dir / "serve.log"
    cmd = [sys.executable, "-m", "usvdash", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--sim-speed", str(sim_speed), "--no-viser", *(extra_args or [])]
    log_file = log_path.open("wb")
    proc = subprocess.Popen(cmd, env=env, stdout=log_file, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    operator = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"}, timeout=5)
    viewer = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {VIEWER_TOKEN}"}, timeout=5)
    server = Server(base, proc, operator, viewer, sim_speed, log_path)
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"usvdash serve exited with {proc.returncode}:\n{server.log_tail()}")
        try:
            if operator.get("/api/status").status_code == 200:
                return server
        except httpx.TransportError:
            pass
        if time.monotonic() > deadline:
            stop_server(server)
            raise RuntimeError(f"usvdash serve not up after {START_TIMEOUT_S:.0f} s:\n{server.log_tail()}")
        time.sleep(0.2)


def stop_server(server: Server) -> None:
    server.operator.close()
    server.viewer.close()
    server.proc.terminate()
    try:
        server.proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        server.proc.kill()
        server.proc.wait(timeout=5)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = start_server(tmp_path_factory.mktemp("serve"), SIM_SPEED)
    yield srv
    stop_server(srv)


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    if not CHROMIUM.exists():
        pytest.skip(f"Debian's chromium not found at {CHROMIUM} (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture()
def settled(server: Server) -> Server:
    server.settle()
    return server
