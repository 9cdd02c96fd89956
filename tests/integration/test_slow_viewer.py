"""A remote viewer on a 1 Mbit/s, 200 ms link gets a live picture; the others and the loop do not notice.

Real network: a namespace + veth whose both ends are shaped by ``tc tbf`` (1 Mbit/s) with 100 ms
of delay each way (200 ms round trip; ``tc netem`` where the kernel has it, else a delay relay in
the namespace). The server listens on 127.0.0.1 (fast viewers) and on the veth (the slow one).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import uvicorn
from fastapi import FastAPI
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from usvdash.api.app import create_app
from usvdash.api.auth import Authenticator
from usvdash.api.server_options import uvicorn_options
from usvdash.config import load_settings

from .conftest import OPERATOR, VIEWER
from .netlink import LinkUnavailable, ShapedLink

pytestmark = pytest.mark.slow
RUN_S = 20.0
WARM_UP_S = 3.0


class FastViewer(threading.Thread):
    """A loopback viewer (acking or not) that records each frame's age on arrival (bounded)."""

    def __init__(self, port: int, ack: bool, max_s: float) -> None:
        super().__init__(daemon=True)
        self.url = f"ws://127.0.0.1:{port}/ws/video" + ("?ack=1" if ack else "")
        self.ack, self.max_s = ack, max_s
        self.frames: list[tuple[float, float, int]] = []
        self.stop = threading.Event()

    def run(self) -> None:
        start = time.time()
        with connect(self.url, additional_headers={"Authorization": f"Bearer {VIEWER}"},
                     max_size=2**22) as ws:
            while not self.stop.is_set() and time.time() - start < self.max_s:
                try:
                    message = ws.recv(timeout=2)
                except (TimeoutError, ConnectionClosed):
                    continue
                now = time.time()
                assert isinstance(message, bytes), "/ws/video sends binary frames only"
                n = int.from_bytes(message[:4], "little")
                meta = json.loads(message[4 : 4 + n])
                self.frames.append((now - start, now - meta["t_wall_s"], meta.get("level", 0)))
                if self.ack:
                    ws.send(json.dumps({"type": "ack", "seq": meta["seq"]}))


@pytest.fixture()
def shaped_server() -> Iterator[tuple[FastAPI, ShapedLink, int, int]]:
    try:
        link = ShapedLink.create(rate="1mbit", delay_ms=100)
    except LinkUnavailable as exc:
        pytest.skip(f"no shaped link on this machine: {exc}")
    overrides: dict[str, Any] = {"api.enable_viser": False, "sim.sea.state": "calm",
                                 "api.allowed_hosts": [link.host_ip]}
    settings = load_settings(**overrides)
    app = create_app(settings, Authenticator([OPERATOR], [VIEWER]))
    sockets = []
    for host in ("127.0.0.1", link.host_ip):
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((host, 0))
        sockets.append(s)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", **uvicorn_options(settings)))
    thread = threading.Thread(target=server.run, kwargs={"sockets": sockets}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        assert server.started, "uvicorn did not start"
        yield app, link, sockets[0].getsockname()[1], sockets[1].getsockname()[1]
    finally:
        server.should_exit = True
        thread.join(timeout=15)
        for s in sockets:
            s.close()
        link.remove()


def _p(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def test_a_viewer_on_a_1_mbit_200_ms_link_gets_a_live_picture(
        shaped_server: tuple[FastAPI, ShapedLink, int, int]) -> None:
    app, link, local_port, link_port = shaped_server
    fast = FastViewer(local_port, ack=True, max_s=RUN_S + 30)
    legacy = FastViewer(local_port, ack=False, max_s=RUN_S + 30)
    fast.start()
    legacy.start()
    script = Path(__file__).with_name("slowlink_viewer.py")
    cmd = [*link.exec_prefix(), sys.executable, str(script),
           "--url", f"ws://{link.host_ip}:{link_port}/ws/video?ack=1", "--token", VIEWER,
           "--duration-s", str(RUN_S), "--delay-ms", "0" if link.netem else "100"]
    loop = app.state.loop
    t_sim0, t_wall0 = loop.status()["t_s"], time.monotonic()
    loop_hz: list[float] = []
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        while proc.poll() is None and time.monotonic() - t_wall0 < RUN_S + 30:
            time.sleep(0.5)
            if time.monotonic() - t_wall0 >= WARM_UP_S:  # the rate meter needs its 2 s window first
                loop_hz.append(loop.status()["loop_hz"])
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        fast.stop.set()
        legacy.stop.set()
        fast.join(timeout=5)
        legacy.join(timeout=5)
    assert proc.returncode == 0, err[-2000:]
    sim_advance = loop.status()["t_s"] - t_sim0
    wall = time.monotonic() - t_wall0
    slow = json.loads(out)["frames"]
    slow_ages = [age for t, age, _, _ in slow if t >= WARM_UP_S]
    all_ages = [age for _, age, _, _ in slow]
    levels = [lvl for t, _, lvl, _ in slow if t >= WARM_UP_S]
    slow_kb_s = sum(b for t, _, _, b in slow if t >= WARM_UP_S) / 1000 / (RUN_S - WARM_UP_S)
    fast_ages = [age for t, age, _ in fast.frames if t >= WARM_UP_S]
    fast_levels = [lvl for t, _, lvl in fast.frames if t >= WARM_UP_S]
    legacy_ages = [age for t, age, _ in legacy.frames if t >= WARM_UP_S]
    figures = {
        "delay": "netem" if link.netem else "relay",
        "slow": {"frames": len(slow), "fps": round(len(slow_ages) / (RUN_S - WARM_UP_S), 1),
                 "age_p50_s": round(_p(slow_ages, 50), 3), "age_p95_s": round(_p(slow_ages, 95), 3),
                 "age_p95_whole_run_s": round(_p(all_ages, 95), 3), "kB_s": round(slow_kb_s, 1),
                 "levels": {lvl: levels.count(lvl) for lvl in sorted(set(levels))}},
        "fast_ack": {"fps": round(len(fast_ages) / (RUN_S - WARM_UP_S), 1),
                     "age_p50_s": round(_p(fast_ages, 50), 3), "age_p95_s": round(_p(fast_ages, 95), 3),
                     "level0_share": round(fast_levels.count(0) / max(len(fast_levels), 1), 2)},
        "legacy": {"fps": round(len(legacy_ages) / (RUN_S - WARM_UP_S), 1),
                   "age_p95_s": round(_p(legacy_ages, 95), 3)},
        "loop_hz_min": min(loop_hz), "loop_hz_median": float(np.median(loop_hz)),
        "sim_s_per_wall_s": round(sim_advance / wall, 2),
        "encodes_per_level": app.state.ladder.encodes,
    }
    print("slow-viewer figures:", json.dumps(figures))
    assert len(slow_ages) >= 2 * (RUN_S - WARM_UP_S), "the slow viewer's picture is not live"
    assert _p(slow_ages, 95) <= 1.0, figures
    assert max(levels) > 0, "the slow viewer was never adapted"
    assert fast_levels.count(0) >= 0.8 * len(fast_levels), figures  # the fast viewer keeps full quality
    assert _p(fast_ages, 95) <= 0.5 and _p(legacy_ages, 95) <= 0.5, figures
    assert sim_advance > 0.0, figures  # the loop kept running (its rate is the figure printed)
