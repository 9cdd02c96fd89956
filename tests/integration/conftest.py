"""A real uvicorn server on 127.0.0.1 (port 0), in a thread of the test process."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import pytest
import uvicorn
from fastapi import FastAPI

from usvdash.api.app import create_app
from usvdash.api.auth import Authenticator
from usvdash.api.server_options import uvicorn_options
from usvdash.config import load_settings
from usvdash.sim import world as sim_world

OPERATOR = "op-secret-token"
OPERATOR2 = "op2-secret-token"
VIEWER = "viewer-secret-token"


@dataclass
class LiveServer:
    base_url: str
    port: int
    app: FastAPI

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.base_url, headers=headers, timeout=10.0)

    def ws_url(self, path: str) -> str:
        return f"ws://127.0.0.1:{self.port}{path}"

    @property
    def loop(self) -> Any:
        return self.app.state.loop


def _serve(sim_speed: float, **overrides: Any) -> Generator[LiveServer, None, None]:
    settings = load_settings(**{"api.enable_viser": False, "sim.sea.state": "calm", **overrides})
    auth = Authenticator([OPERATOR, OPERATOR2], [VIEWER])
    app = create_app(settings, auth, sim_speed=sim_speed)
    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning",
                            **uvicorn_options(settings))
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("uvicorn did not start")
        time.sleep(0.05)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield LiveServer(f"http://127.0.0.1:{port}", port, app)
    finally:
        server.should_exit = True
        thread.join(timeout=15)
        assert not thread.is_alive(), "server thread did not stop"
        with socket.socket() as probe:  # nothing listens on the port after shutdown
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind(("127.0.0.1", port))


@pytest.fixture(scope="module")
def live_server() -> Iterator[LiveServer]:
    yield from _serve(sim_speed=1.0)


@pytest.fixture(scope="module")
def viz_server() -> Iterator[LiveServer]:
    """With the viser 3D scene on (127.0.0.1, any free port), proxied under /viz/."""
    yield from _serve(sim_speed=1.0, **{"api.enable_viser": True})


@pytest.fixture(scope="module")
def fast_server() -> Iterator[LiveServer]:
    """Sim time at 3x wall time, for closed-loop checks."""
    yield from _serve(sim_speed=3.0)


@pytest.fixture
def no_world_built(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[int]]:
    """Counts every simulator ``World`` built in this process during the test, and expects none."""
    built: list[int] = []
    original = sim_world.World.__init__

    def counting(self: sim_world.World, *a: Any, **kw: Any) -> None:
        built.append(1)
        original(self, *a, **kw)

    monkeypatch.setattr(sim_world.World, "__init__", counting)
    yield built
    assert built == [], "a simulator World was built in the dashboard's process"
