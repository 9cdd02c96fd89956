#!/usr/bin/env python3
"""Load and fault figures of the operator link: many viewers, a slow one, ones that never read.

Starts a real ``usvdash serve`` (embedded simulator, 640x480 at 30 fps, 127.0.0.1 only, no 3D
scene) and runs these cases one after another, each for ``--seconds`` (bounded):

- ``0``: nobody watching (the baseline of the rates on this machine, at this moment);
- ``1``, ``10``, ``20``: that many viewers on ``/ws/video?ack=1`` (as the page), reading and acking;
- ``10+slow``: 10 such viewers and one slow one, which takes each frame as a 1 Mbit/s link with
  100 ms each way would (it waits ``bytes / 125000`` s per frame, then 100 ms, before it acks);
- ``10+stalled``: 10 viewers, plus 5 that never read (plain ``/ws/video``) and 5 that never ack.

- ``20plain``: 20 viewers on plain ``/ws/video`` (no acks, no adaptation), for comparison.

Per case: the server process's CPU use (percent of one core), the control and camera rates
(``GET /api/status``, mean of 1 Hz samples), each viewer's frame age on arrival (p50/p95,
``time.time() - t_wall_s``: same host, same clock), fps and level, and the server's resident
memory before and after. Prints one JSON object.

    python3 bench/bench_load.py --seconds 10
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import platform
import struct
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psutil
import websockets
from serving import (  # bench/serving.py (scripts run from this folder)
    VIEWER_TOKEN,
    free_port,
    start_server,
    stop_server,
)

SLOW_BYTES_PER_S, SLOW_ONE_WAY_S = 125000.0, 0.1


async def viewer(url: str, until: float, *, ack: bool, slow: bool = False, read: bool = True) -> dict[str, Any]:
    ages, levels, nbytes, start = [], [], 0, time.time()
    after: list[float] = []  # ages from the third second on (the slow viewer has found its level)
    headers = {"Authorization": f"Bearer {VIEWER_TOKEN}"}
    async with websockets.connect(url + ("?ack=1" if ack else ""), additional_headers=headers,
                                  compression=None, max_size=2**22) as ws:
        if not read:  # connected, never reads (or acks): what does it cost the others?
            await asyncio.sleep(max(until - time.time(), 0))
            return {"kind": "never reads" if not ack else "never acks"}
        pending: set[asyncio.Task] = set()
        link_free = 0.0  # the slow viewer's model link: when its last frame has been sent through
        while time.time() < until:
            try:
                message = await asyncio.wait_for(ws.recv(), timeout=max(until - time.time(), 0.01))
            except TimeoutError:
                break
            assert isinstance(message, bytes), "/ws/video sends binary frames only"
            (n,) = struct.unpack_from("<I", message)
            meta = json.loads(message[4 : 4 + n])
            arrived = time.time()
            if slow:  # when a 1 Mbit/s link with 100 ms one-way delay would deliver it (pipelined)
                link_free = max(arrived, link_free) + len(message) / SLOW_BYTES_PER_S
                arrived = link_free + SLOW_ONE_WAY_S
            ages.append(arrived - meta["t_wall_s"])
            if arrived - start >= 2.0:
                after.append(ages[-1])
            levels.append(meta.get("level", 0))
            nbytes += len(message)
            if ack:
                async def send_ack(seq: int = meta["seq"], at: float = arrived) -> None:
                    if slow:  # the ack leaves on delivery and takes the way back
                        await asyncio.sleep(max(at + SLOW_ONE_WAY_S - time.time(), 0))
                    with contextlib.suppress(websockets.ConnectionClosed):
                        await ws.send(json.dumps({"type": "ack", "seq": seq}))
                task = asyncio.create_task(send_ack())
                pending.add(task)
                task.add_done_callback(pending.discard)
    return {"kind": "slow" if slow else "ack" if ack else "plain", "ages": ages, "after": after,
            "levels": levels, "bytes": nbytes}


def summarise(result: dict[str, Any], seconds: float) -> dict[str, Any]:
    ages = result.pop("ages", None)
    if ages is None:
        return result
    levels, after = result.pop("levels"), result.pop("after")
    return {"kind": result["kind"], "fps": round(len(ages) / seconds, 1),
            "age_p95_ms_after_2s": round(float(np.percentile(after, 95)) * 1000, 1) if after else None,
            "age_p50_ms": round(float(np.percentile(ages, 50)) * 1000, 1) if ages else None,
            "age_p95_ms": round(float(np.percentile(ages, 95)) * 1000, 1) if ages else None,
            "kB_s": round(result["bytes"] / 1000 / seconds, 1),
            "level_mode": max(set(levels), key=levels.count) if levels else None}


async def run_case(base: str, port: int, client: httpx.Client, proc: psutil.Process, name: str,
                   specs: list[dict[str, Any]], seconds: float) -> dict[str, Any]:
    rss0 = proc.memory_info().rss
    cpu0, t0 = proc.cpu_times(), time.monotonic()
    until = time.time() + seconds
    url = f"ws://127.0.0.1:{port}/ws/video"
    tasks = [asyncio.create_task(viewer(url, until, **spec)) for spec in specs]
    rates: list[tuple[float, float]] = []
    while time.time() < until:
        await asyncio.sleep(1.0)
        status = await asyncio.to_thread(lambda: client.get("/api/status").json())
        rates.append((status["loop_hz"], status["camera_hz"]))
    results = await asyncio.gather(*tasks)
    cpu1, t1 = proc.cpu_times(), time.monotonic()
    await asyncio.sleep(1.0)  # let the server drop the closed sockets
    rss1 = proc.memory_info().rss
    viewers = [summarise(r, seconds) for r in results]
    reading = [v for v in viewers if "age_p95_ms" in v and v["kind"] != "slow"]
    return {
        "case": name, "viewers": len(specs),
        "control_hz": round(float(np.mean([r[0] for r in rates[1:] or rates])), 2),
        "camera_hz": round(float(np.mean([r[1] for r in rates[1:] or rates])), 2),
        "server_cpu_percent": round(100 * (cpu1.user + cpu1.system - cpu0.user - cpu0.system) / (t1 - t0), 1),
        "age_p95_ms_worst_fast_viewer": max((v["age_p95_ms"] or 0) for v in reading) if reading else None,
        "rss_mb_before": round(rss0 / 2**20, 1), "rss_mb_after": round(rss1 / 2**20, 1),
        "per_viewer": viewers,
    }


async def main(args: argparse.Namespace) -> dict[str, Any]:
    port = free_port()
    log_path = Path(tempfile.gettempdir()) / f"usvdash-bench-load-{port}.log"
    server = start_server(port, log_path, args=["--no-viser", "--sea", "calm"])
    base = f"http://127.0.0.1:{port}"
    cases: dict[str, list[dict[str, Any]]] = {
        "0": [],  # the baseline: what the loop does on this machine right now with nobody watching
        "1": [{"ack": True}],
        "10": [{"ack": True}] * 10,
        "20": [{"ack": True}] * 20,
        "10+slow": [{"ack": True}] * 10 + [{"ack": True, "slow": True}],
        "10+stalled": [{"ack": True}] * 10 + [{"ack": False, "read": False}] * 5
                      + [{"ack": True, "read": False}] * 5,
        "20plain": [{"ack": False}] * 20,  # for comparison: 20 viewers that do not ack (no adaptation)
    }
    try:
        with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {VIEWER_TOKEN}"}, timeout=10) as client:
            await asyncio.sleep(2.0)  # the camera and the rate meters settle
            proc = psutil.Process(server.pid)
            out = [await run_case(base, port, client, proc, name, specs, args.seconds)
                   for name, specs in cases.items() if args.only is None or name in args.only]
    finally:
        stop_server(server)
    return {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "load_avg_1m_at_end": round(os.getloadavg()[0], 2)},
        "seconds_per_case": args.seconds,
        "cases": out,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each case (default 10)")
    parser.add_argument("--only", nargs="*", help="run only these cases: 0 1 10 20 10+slow 10+stalled 20plain")
    arguments = parser.parse_args()
    if not 1 <= arguments.seconds <= 120:
        raise SystemExit(f"--seconds must be in 1..120, got {arguments.seconds}")
    print(json.dumps(asyncio.run(main(arguments)), indent=1))
