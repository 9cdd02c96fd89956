#!/usr/bin/env python3
"""The page's video frame rate with the 3D view (or the chart) closed and opened, and their ratio, in one run.

Starts a real ``usvdash serve`` with the viser 3D scene on (embedded simulator, loopback), logs the
page in in Debian's chromium (1280x720) and counts the frames the page itself draws
(``window.__usvdash.framesShown``) over ``--duration-s`` with the panel closed (the default: no
iframe, no map), then opened (the scene loads in its iframe; or the chart loads Leaflet and draws),
then closed again; each phase after a settling time. The ratio is ``opened / closed`` (1.0 = the
panel costs nothing). ``--panel chart`` measures the chart instead of the 3D view. Prints one JSON object.

    python3 bench/bench_page_fps.py --duration-s 10
    python3 bench/bench_page_fps.py --panel chart --duration-s 10
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from serving import OPERATOR_TOKEN, free_port, start_server  # bench/serving.py (scripts run from this folder)

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def frames_per_s(page: Any, duration_s: float) -> float:
    a = page.evaluate("() => window.__usvdash.framesShown")
    t0 = time.monotonic()
    page.wait_for_timeout(duration_s * 1000)
    b = page.evaluate("() => window.__usvdash.framesShown")
    return (b - a) / (time.monotonic() - t0)


def open_panel(page: Any, panel: str) -> None:
    page.locator(f"#{panel}-summary").scroll_into_view_if_needed()
    page.click(f"#{panel}-summary")
    if panel == "viz":
        page.wait_for_selector("#viz-frame", state="attached")
        page.frame_locator("#viz-frame").locator("canvas[data-engine]").wait_for(state="visible", timeout=30_000)
    else:
        page.wait_for_function("() => window.__usvdash.chart.loaded && window.__usvdash.chart.draws > 0",
                               timeout=30_000)


def close_panel(page: Any, panel: str) -> None:
    page.click(f"#{panel}-summary")
    if panel == "viz":
        page.wait_for_selector("#viz-frame", state="detached")
    else:
        page.wait_for_function("() => !window.__usvdash.chart.open", timeout=10_000)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration-s", type=float, default=10.0, help="counting time per phase")
    ap.add_argument("--settle-s", type=float, default=3.0, help="wait after each change before counting")
    ap.add_argument("--panel", choices=("viz", "chart"), default="viz",
                    help="which panel to open: the 3D view (viz) or the chart")
    args = ap.parse_args()
    if not (args.duration_s > 0 and args.settle_s >= 0):
        raise SystemExit("--duration-s must be > 0 and --settle-s >= 0")
    from playwright.sync_api import sync_playwright

    port = free_port()
    log_path = Path(tempfile.gettempdir()) / f"usvdash-bench-page-fps-{port}.log"
    proc = start_server(port, log_path, env={"USVDASH_API__VISER_PORT": str(free_port())})
    out: dict[str, Any] = {"machine": platform.machine(), "cpus": os.cpu_count(),
                           "load_avg_1min": os.getloadavg()[0], "duration_s": args.duration_s, "panel": args.panel}
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.goto(f"http://127.0.0.1:{port}/")
            page.fill("#token-input", OPERATOR_TOKEN)
            page.click("#login-btn")
            page.wait_for_function("() => window.__usvdash && window.__usvdash.framesShown >= 5", timeout=30_000)
            if args.panel == "viz":
                page.wait_for_function("() => !document.getElementById('viz-panel').hidden", timeout=10_000)
            page.wait_for_timeout(args.settle_s * 1000)
            out["closed_fps"] = round(frames_per_s(page, args.duration_s), 2)
            out["iframes_when_closed"] = page.locator("iframe").count()
            out["chart_draws_when_closed"] = page.evaluate("() => window.__usvdash.chart.draws")
            open_panel(page, args.panel)
            page.wait_for_timeout(args.settle_s * 1000)
            draws = page.evaluate("() => window.__usvdash.chart.draws")
            out["opened_fps"] = round(frames_per_s(page, args.duration_s), 2)
            if args.panel == "chart":
                out["chart_draws_per_s"] = round(
                    (page.evaluate("() => window.__usvdash.chart.draws") - draws) / args.duration_s, 2)
            close_panel(page, args.panel)
            page.wait_for_timeout(args.settle_s * 1000)
            out["closed_again_fps"] = round(frames_per_s(page, args.duration_s), 2)
            browser.close()
        out["ratio_opened_to_closed"] = round(out["opened_fps"] / max(out["closed_fps"], 1e-9), 3)
        out["load_avg_1min_after"] = os.getloadavg()[0]
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
