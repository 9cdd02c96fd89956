#!/usr/bin/env python3
"""Does the web server's load reach the control loop? The loop's own period and frame age, idle
and under each load of issue 27, in one run.

Starts a real ``usvdash serve`` (embedded simulator, 127.0.0.1, no 3D scene, not recording; the
loop in its own process) and runs, one after another, each for ``--seconds``:

- ``idle``: nobody connected (the reference of this run, on this machine, at this moment);
- ``health50``: 50 threads calling ``GET /api/health`` (no token) back to back;
- ``logins1000``: 1000 concurrent ``POST /api/login`` (the viewer token), again as each ends;
- ``ackflood``: one viewer on ``/ws/video?ack=1`` sending acks as fast as it can (reconnecting);
- ``operators10``: 10 operator sockets on ``/ws/control`` sending heartbeats as fast as they can
  (reconnecting after each close);
- ``sockets600``: 600 sockets open on ``/ws/telemetry``, each reading.

The figures are what the loop reports of itself (``Status.loop_period``: median and worst time
from one control period to the next, and the age of the newest frame at each period, over its
last 2 s), read with ``GET /api/status`` after the first 2 s of each load. Goal (issue 27): the
median period within 5 % of idle and the worst under 2x the nominal period under every load.
The load runs in this script's process at ``--load-nice`` (10): on a boat the clients are other
machines, here they share the cores with the server. Prints one JSON object.

    python3 bench/bench_loop_isolation.py --seconds 4
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import platform
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psutil
import websockets
from serving import OPERATOR_TOKEN, VIEWER_TOKEN, free_port, start_server, stop_server  # bench/serving.py

WINDOW_S = 2.0
"""The loop's own window (usvdash.pipeline.rates.PeriodMeter): samples start after it."""


class Load:
    """A load running in its own thread (an asyncio loop or plain threads) until ``stop``."""

    def __init__(self, run: Callable[[threading.Event, dict[str, int]], None]) -> None:
        self.stop_event, self.counts = threading.Event(), {"ok": 0, "refused": 0}
        self._thread = threading.Thread(target=run, args=(self.stop_event, self.counts), daemon=True)

    def __enter__(self) -> Load:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_event.set()
        self._thread.join(20)


def health50(base: str) -> Load:
    def run(stop: threading.Event, counts: dict[str, int]) -> None:
        def worker() -> None:
            with httpx.Client(base_url=base, timeout=10) as c:
                while not stop.is_set():
                    try:
                        ok = c.get("/api/health").status_code == 200
                    except httpx.HTTPError:
                        ok = False
                    counts["ok" if ok else "refused"] += 1
        threads = [threading.Thread(target=worker, daemon=True) for _ in range(50)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(20)
    return Load(run)


def logins1000(base: str) -> Load:
    async def main(stop: threading.Event, counts: dict[str, int]) -> None:
        limits = httpx.Limits(max_connections=1000, max_keepalive_connections=0)
        async with httpx.AsyncClient(base_url=base, timeout=20, limits=limits) as c:
            async def one() -> None:
                while not stop.is_set():
                    try:
                        r = await c.post("/api/login", json={"token": VIEWER_TOKEN})
                        counts["ok" if r.status_code == 200 else "refused"] += 1
                    except httpx.HTTPError:
                        counts["refused"] += 1
            await asyncio.gather(*(one() for _ in range(1000)))
    return Load(lambda stop, counts: asyncio.run(main(stop, counts)))


def _flood(url: str, token: str, message: str, sockets: int) -> Load:
    async def main(stop: threading.Event, counts: dict[str, int]) -> None:
        async def one() -> None:
            while not stop.is_set():
                try:
                    async with websockets.connect(url, additional_headers={"Authorization": f"Bearer {token}"},
                                                  max_size=2**23, open_timeout=10) as ws:
                        while not stop.is_set():
                            await ws.send(message)
                            counts["ok"] += 1
                            if counts["ok"] % 200 == 0:
                                await asyncio.sleep(0)
                except (OSError, websockets.WebSocketException, TimeoutError):
                    counts["refused"] += 1
                    await asyncio.sleep(0.01)
        await asyncio.gather(*(one() for _ in range(sockets)))
    return Load(lambda stop, counts: asyncio.run(main(stop, counts)))


def sockets600(ws_base: str) -> Load:
    async def main(stop: threading.Event, counts: dict[str, int]) -> None:
        async def one() -> None:
            try:
                async with websockets.connect(ws_base + "/ws/telemetry", open_timeout=20,
                                              additional_headers={"Authorization": f"Bearer {VIEWER_TOKEN}"}) as ws:
                    counts["ok"] += 1
                    while not stop.is_set():
                        with contextlib.suppress(TimeoutError):
                            await asyncio.wait_for(ws.recv(), 0.5)
            except (OSError, websockets.WebSocketException, TimeoutError):
                counts["refused"] += 1
        await asyncio.gather(*(one() for _ in range(600)))
    return Load(lambda stop, counts: asyncio.run(main(stop, counts)))


def measure(client: httpx.Client, load: Load | None, seconds: float) -> dict[str, Any]:
    """Samples of the loop's own report once its window lies inside the load."""
    samples: list[dict[str, Any]] = []
    polls_failed = 0
    with contextlib.ExitStack() as stack:
        if load is not None:
            stack.enter_context(load)
        start = time.monotonic()
        next_s = start + WINDOW_S
        while time.monotonic() < start + seconds or not samples:
            time.sleep(max(0.0, next_s - time.monotonic()))
            next_s += 0.5
            try:
                status = client.get("/api/status").json()
            except (httpx.HTTPError, ValueError):
                polls_failed += 1
                if time.monotonic() > start + seconds + 30:
                    break
                continue
            if status.get("loop_period"):
                samples.append({**status["loop_period"], "loop_hz": status["loop_hz"]})
    if not samples:
        return {"samples": 0, "polls_failed": polls_failed}
    ages = [s["frame_age_median_ms"] for s in samples if s["frame_age_median_ms"] is not None]
    worst_ages = [s["frame_age_worst_ms"] for s in samples if s["frame_age_worst_ms"] is not None]
    return {
        "samples": len(samples), "polls_failed": polls_failed,
        "period_median_ms": round(float(np.median([s["median_ms"] for s in samples])), 2),
        "period_worst_ms": round(max(s["worst_ms"] for s in samples), 2),
        "loop_hz": round(float(np.median([s["loop_hz"] for s in samples])), 2),
        "frame_age_median_ms": round(float(np.median(ages)), 1) if ages else None,
        "frame_age_worst_ms": round(max(worst_ages), 1) if worst_ages else None,
        "load": dict(load.counts) if load is not None else None,
    }


def main(args: argparse.Namespace) -> dict[str, Any]:
    port = free_port()
    log_path = Path(tempfile.gettempdir()) / f"usvdash-bench-isolation-{port}.log"
    server = start_server(port, log_path, args=["--no-viser", "--sea", "calm", "--tracker", args.tracker])
    base, ws_base = f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}"
    loads: dict[str, Callable[[], Load | None]] = {
        "idle": lambda: None,
        "health50": lambda: health50(base),
        "logins1000": lambda: logins1000(base),
        "ackflood": lambda: _flood(ws_base + "/ws/video?ack=1", VIEWER_TOKEN, '{"type":"ack","seq":1}', 1),
        "operators10": lambda: _flood(ws_base + "/ws/control", OPERATOR_TOKEN, '{"type":"heartbeat"}', 10),
        "sockets600": lambda: sockets600(ws_base),
    }
    out: dict[str, Any] = {}
    os.nice(args.load_nice)  # the load stands for clients on other machines: here it shares the cores
    try:
        with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"}, timeout=10) as c:
            time.sleep(2.0)  # the camera and the meters settle
            rate_hz = float(c.get("/api/status").json()["loop_hz"]) or 50.0
            api = psutil.Process(server.pid)
            for name, make in loads.items():
                if args.only and name not in args.only:
                    continue
                cpu0 = api.cpu_times()
                t0 = time.monotonic()
                out[name] = measure(c, make(), args.seconds)
                cpu1 = api.cpu_times()
                out[name]["api_cpu_percent"] = round(100 * (cpu1.user + cpu1.system - cpu0.user - cpu0.system)
                                                     / (time.monotonic() - t0), 1)
                time.sleep(1.0)  # sockets closed, the server quiet again
    finally:
        stop_server(server)
    from usvdash.config import load_settings

    nominal_ms = 1000.0 / load_settings().control.rate_hz  # the server's settings: the same environment
    idle = out.get("idle", {}).get("period_median_ms")
    for r in out.values():
        if "period_median_ms" in r:
            r["median_within_5pct_of_idle"] = None if idle is None else abs(r["period_median_ms"] - idle) <= 0.05 * idle
            r["worst_under_2x_nominal"] = r["period_worst_ms"] < 2 * nominal_ms
    return {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "load_avg_1m_at_end": round(os.getloadavg()[0], 2)},
        "seconds_per_load": args.seconds, "nominal_period_ms": nominal_ms, "load_nice": args.load_nice,
        "loop_hz_at_start": rate_hz, "loads": out,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="length of each load (default 4, at least 2.5)")
    parser.add_argument("--tracker", default="csrt", help="the tracker the loop runs (default csrt)")
    parser.add_argument("--load-nice", type=int, default=10,
                        help="niceness of this script's load (default 10; 0: compete with the server as equals)")
    parser.add_argument("--only", nargs="*",
                        help="only these loads: idle health50 logins1000 ackflood operators10 sockets600")
    arguments = parser.parse_args()
    if not 2.5 <= arguments.seconds <= 60:
        raise SystemExit(f"--seconds must be in 2.5..60, got {arguments.seconds}")
    print(json.dumps(main(arguments), indent=1))
