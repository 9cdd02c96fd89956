"""Browser test set-up: a real ``usvdash serve`` in a subprocess, Debian's chromium via Playwright.

The server gets fixed tokens through the environment and a port picked by binding to port 0 and
closing (``serve --port 0`` would not tell us the port). Tests that need the target boat where the
scenario starts it (15 m ahead) get a fresh server each (~4 s to start); the closed-loop one runs the
sim ``USVDASH_BROWSER_SIM_SPEED`` times faster than the wall clock (default 2).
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
    log_file: Any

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


def start_server(tmp_dir: Path, sim_speed: float, extra_args: list[str] | None = None,
                 port: int | None = None) -> Server:
    port = port or free_port()
    env = dict(os.environ)
    env["USVDASH_API__OPERATOR_TOKENS"] = f'["{OPERATOR_TOKEN}"]'
    env["USVDASH_API__VIEWER_TOKENS"] = f'["{VIEWER_TOKEN}"]'
    log_path = tmp_dir / f"serve-{port}-{time.monotonic_ns()}.log"
    cmd = [sys.executable, "-m", "usvdash", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--sim-speed", str(sim_speed), "--no-viser", *(extra_args or [])]
    log_file = log_path.open("wb")
    proc = subprocess.Popen(cmd, env=env, stdout=log_file, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    operator = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"}, timeout=5)
    viewer = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {VIEWER_TOKEN}"}, timeout=5)
    server = Server(base, proc, operator, viewer, sim_speed, log_path, log_file)
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        if proc.poll() is not None:
            log_file.close()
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
    server.log_file.close()


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One server for the tests that do not care where the boats are (sim at wall-clock speed)."""
    srv = start_server(tmp_path_factory.mktemp("serve"), 1.0)
    yield srv
    stop_server(srv)


NEAR_M = 20.0
"""Farther than this the boat is under ~0.2 % of the frame, and a 1 % pick box is mostly sea."""


class ScenePool:
    """One server reused while its boat is still near and in view; restarted (a new world, the boat
    15 m ahead) only when it has wandered off. Saves a ~4 s start per test."""

    def __init__(self, tmp_dir: Path) -> None:
        self.tmp_dir, self.current, self.starts = tmp_dir, None, 0

    def get(self) -> Server:
        if self.current is not None:
            self.current.settle()
            truth = self.current.truth()
            box = truth["box"]
            if box and truth["range_m"] <= NEAR_M and 0.15 * 640 < box[0] + box[2] / 2 < 0.85 * 640:
                return self.current
            stop_server(self.current)
        self.current = start_server(self.tmp_dir, 1.0)
        self.starts += 1
        return self.current

    def close(self) -> None:
        if self.current is not None:
            stop_server(self.current)


@pytest.fixture(scope="session")
def scene_pool(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ScenePool]:
    pool = ScenePool(tmp_path_factory.mktemp("scene"))
    yield pool
    pool.close()


@pytest.fixture()
def fresh_server(scene_pool: ScenePool) -> Server:
    """A settled server whose target boat is near (<= NEAR_M) and in the middle of the view."""
    return scene_pool.get()


@pytest.fixture()
def fast_server(tmp_path: Path) -> Iterator[Server]:
    """A new world whose sim clock runs SIM_SPEED times faster, for the 60 s closed-loop check."""
    srv = start_server(tmp_path, SIM_SPEED)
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
