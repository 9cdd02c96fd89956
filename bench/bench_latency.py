#!/usr/bin/env python3
"""Glass-to-glass latency of the dashboard video, and the loop rates with 10 viewers connected.

Starts a real ``usvdash serve`` (embedded simulator, 640x480 at 30 fps, loopback), opens the page in
Debian's chromium and reads what the page itself records per displayed frame:

    latency_ms = (Date.now() / 1000 - t_wall_s) * 1000

where ``t_wall_s`` is the server's ``time.time()`` stamp in the frame's metadata and ``Date.now()`` is
read when the page draws that frame on its requestAnimationFrame (same machine, same clock). Then 9
more viewers join (WebSocket clients that take video + telemetry like the page, or more browser tabs
with ``--viewer-kind browser``) and the same figures are taken again, with the server's control-loop
and camera rates from ``GET /api/status``. Prints one JSON object.

Goals (issue 4): latency p50 <= 50 ms, p95 <= 100 ms; camera (perception) rate 30 Hz within 5 % with
10 viewers; the control loop keeps its own rate (control.rate_hz).

    python3 bench/bench_latency.py --duration-s 10
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
from serving import VIEWER_TOKEN, free_port, start_server  # bench/serving.py (scripts run from this folder)
from tqdm import tqdm

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


class WsViewer(threading.Thread):
    """A program viewer: reads /ws/video and /ws/telemetry as fast as they come, counts frames."""

    def __init__(self, port: int, stop: threading.Event) -> None:
        super().__init__(daemon=True)
        self.port, self.stop, self.frames = port, stop, 0
        self.error: str | None = None

    def run(self) -> None:
        from websockets.sync.client import connect

        base = f"ws://127.0.0.1:{self.port}"
        try:
            with connect(f"{base}/ws/video?token={VIEWER_TOKEN}", max_size=None, compression=None) as video, \
                 connect(f"{base}/ws/telemetry?token={VIEWER_TOKEN}", compression=None) as tele:
                while not self.stop.is_set():
                    try:
                        video.recv(timeout=0.2)
                        self.frames += 1
                        while True:
                            tele.recv(timeout=0)
                    except TimeoutError:
                        continue
        except Exception as exc:  # recorded and reported, never silent
            self.error = repr(exc)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    k = (len(ordered) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (k - lo)


def open_page(browser: Any, base: str) -> Any:
    """A logged-in page showing frames. Every script here is a function (``() => ...``): the page's
    CSP forbids eval, which Playwright needs to re-run a bare expression string."""
    page = browser.new_page(viewport={"width": 1440, "height": 900})
    page.goto(base + "/")
    page.fill("#token-input", VIEWER_TOKEN)
    page.click("#login-btn")
    page.wait_for_function("() => window.__usvdash && window.__usvdash.framesShown >= 10", timeout=30_000)
    return page


def measure(page: Any, api: httpx.Client, duration_s: float, label: str) -> dict[str, Any]:
    """Latency of the frames the page shows in ``duration_s``, and the server's rates meanwhile."""
    page.evaluate("() => { window.__usvdash.latencies_ms = []; }")
    shown0 = page.evaluate("() => window.__usvdash.framesShown")
    loop_hz, camera_hz = [], []
    t_end = time.monotonic() + duration_s
    with tqdm(total=round(duration_s), desc=label, unit="s", file=sys.stderr, leave=False) as bar:
        while (left := t_end - time.monotonic()) > 0:
            time.sleep(min(0.5, left))
            s = api.get("/api/status").json()
            loop_hz.append(s["loop_hz"])
            camera_hz.append(s["camera_hz"])
            bar.n = round(duration_s - max(0.0, t_end - time.monotonic()))
            bar.refresh()
    lat = page.evaluate("() => window.__usvdash.latencies_ms.slice()")
    shown = page.evaluate("() => window.__usvdash.framesShown") - shown0
    if len(lat) < 10:
        raise SystemExit(f"{label}: only {len(lat)} frames shown in {duration_s} s")
    return {
        "frames_shown": shown, "fps_shown": round(shown / duration_s, 2),
        "latency_ms": {"p50": round(percentile(lat, 0.5), 1), "p95": round(percentile(lat, 0.95), 1),
                       "mean": round(statistics.fmean(lat), 1), "max": round(max(lat), 1), "n": len(lat)},
        "loop_hz": {"median": round(statistics.median(loop_hz), 2), "min": round(min(loop_hz), 2)},
        "camera_hz": {"median": round(statistics.median(camera_hz), 2), "min": round(min(camera_hz), 2)},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=10.0, help="measuring time per phase")
    ap.add_argument("--warmup-s", type=float, default=3.0)
    ap.add_argument("--viewers", type=int, default=10, help="viewers in the second phase, the page included")
    ap.add_argument("--viewer-kind", choices=("ws", "browser"), default="ws")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--log", type=Path, default=Path(tempfile.gettempdir()) / "usvdash-bench-serve.log")
    args = ap.parse_args(argv)
    if args.viewers < 1 or args.duration_s <= 0:
        raise SystemExit("--viewers must be >= 1 and --duration-s > 0")

    from playwright.sync_api import sync_playwright

    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc = start_server(port, args.log, args=["--no-viser"], env={
        "USVDASH_SIM__CAMERA__WIDTH_PX": str(args.width), "USVDASH_SIM__CAMERA__HEIGHT_PX": str(args.height),
        "USVDASH_SIM__CAMERA__FPS": str(args.fps),
    })
    api = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {VIEWER_TOKEN}"}, timeout=5)
    stop = threading.Event()
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = open_page(browser, base)
            time.sleep(args.warmup_s)
            one = measure(page, api, args.duration_s, "1 viewer")
            extra: list[Any] = []
            for _ in range(args.viewers - 1):
                if args.viewer_kind == "ws":
                    v = WsViewer(port, stop)
                    v.start()
                    extra.append(v)
                else:
                    extra.append(open_page(browser, base))
            time.sleep(args.warmup_s)
            many = measure(page, api, args.duration_s, f"{args.viewers} viewers")
            if args.viewer_kind == "ws":
                many["extra_viewer_fps"] = [round(v.frames / (args.duration_s + args.warmup_s), 1) for v in extra]
                many["extra_viewer_errors"] = [v.error for v in extra if v.error]
            browser.close()
    finally:
        stop.set()
        api.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()

    p50, p95 = one["latency_ms"]["p50"], one["latency_ms"]["p95"]
    cam = many["camera_hz"]["median"]
    result = {
        "benchmark": "dashboard glass-to-glass latency and loop rate",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "video": {"width_px": args.width, "height_px": args.height, "fps": args.fps, "transport": "loopback"},
        "viewer_kind": args.viewer_kind,
        "one_viewer": one,
        f"{args.viewers}_viewers": many,
        "goals": {"latency_p50_ms": 50, "latency_p95_ms": 100, "camera_hz": args.fps, "within": 0.05},
        "meets": {
            "latency_p50": p50 <= 50, "latency_p95": p95 <= 100,
            "latency_p95_with_viewers": many["latency_ms"]["p95"] <= 100,
            "camera_rate_with_viewers": abs(cam - args.fps) <= 0.05 * args.fps,
        },
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
