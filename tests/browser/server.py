"""A real ``usvdash serve`` in a subprocess, for the browser tests and nothing else.

The server gets fixed tokens through the environment and a port picked by binding to port 0 and
closing (``serve --port 0`` would not tell us the port), and is polled on ``GET /api/status`` until
it answers (at most 60 s).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
# WebRTC between chromium and the server on one machine: the server's host candidate on loopback
# (api.webrtc.host_addresses) and chromium's loopback candidates shown, not hidden behind mDNS names.
WEBRTC_ENV = {"USVDASH_API__WEBRTC__ENABLED": "true", "USVDASH_API__WEBRTC__HOST_ADDRESSES": '["127.0.0.1"]'}
CHROMIUM_WEBRTC_ARGS = [*CHROMIUM_ARGS, "--allow-loopback-in-peer-connection",
                        "--disable-features=WebRtcHideLocalIpsWithMdns"]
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
        """Back to a known state between tests: nobody holds control (a closed tab's lease is taken
        over and given back), no e-stop, disarmed, no target, no keep-in area."""
        self.operator.post("/api/lease", json={"take_over": True})
        self.operator.put("/api/keep_in", json={}).raise_for_status()
        self.operator.post("/api/reset", json={"confirm": True})
        self.operator.post("/api/disarm")
        self.operator.delete("/api/target")
        self.operator.delete("/api/lease")


def start_server(tmp_dir: Path, sim_speed: float, extra_args: list[str] | None = None,
                 port: int | None = None, *, viser: bool = False, env_extra: dict[str, str] | None = None) -> Server:
    """``viser=True`` also starts the 3D scene (on a free port of its own). WebRTC is off unless
    ``env_extra`` turns it on (WEBRTC_ENV): the page then takes the JPEG socket at once, as these tests
    expect, instead of an ICE attempt whose outcome depends on the machine's interfaces."""
    port = port or free_port()
    env = {**os.environ, "USVDASH_API__WEBRTC__ENABLED": "false", **(env_extra or {})}
    if viser:
        env["USVDASH_API__VISER_PORT"] = str(free_port())
    env["USVDASH_API__OPERATOR_TOKENS"] = f'["{OPERATOR_TOKEN}"]'
    env["USVDASH_API__VIEWER_TOKENS"] = f'["{VIEWER_TOKEN}"]'
    log_path = tmp_dir / f"serve-{port}-{time.monotonic_ns()}.log"
    cmd = [sys.executable, "-m", "usvdash", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--sim-speed", str(sim_speed), *([] if viser else ["--no-viser"]), *(extra_args or [])]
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


NEAR_M = 20.0
"""Farther than this the boat is under ~0.2 % of the frame, and a 1 % pick box is mostly sea."""


class ScenePool:
    """At most one server at a time (two would fight over the 2 CPU cores), reused while it suits
    the next test: same sim speed and, where a test picks the boat, the boat still near and in view.
    Otherwise it is replaced by a new world (the boat 15 m ahead). Each start costs ~4 s."""

    def __init__(self, tmp_dir: Path) -> None:
        self.tmp_dir, self.starts = tmp_dir, 0
        self.current: Server | None = None

    def get(self, *, need_boat: bool, sim_speed: float = 1.0) -> Server:
        srv = self.current
        if srv is not None and srv.proc.poll() is None and srv.sim_speed == sim_speed:
            srv.settle()
            if not need_boat or self._boat_near(srv):
                return srv
        self.drop()
        self.current = start_server(self.tmp_dir, sim_speed)
        self.starts += 1
        return self.current

    @staticmethod
    def _boat_near(srv: Server) -> bool:
        truth = srv.truth()
        box = truth["box"]
        return bool(box) and truth["range_m"] <= NEAR_M and 0.15 * 640 < box[0] + box[2] / 2 < 0.85 * 640

    def adopt(self, srv: Server) -> None:
        """Take over a server a test started itself."""
        self.current = srv

    def drop(self) -> None:
        if self.current is not None:
            stop_server(self.current)
            self.current = None
