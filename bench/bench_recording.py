#!/usr/bin/env python3
"""The cost of recording to the live loop: loop rate and frame age with and without it, one run.

Runs the live loop (``LiveLoop``, the embedded simulator at 640x480 and 30 fps, a tracker on the
boat, the loop's own two threads on the wall clock, as ``usvdash serve`` runs it) in alternating
phases, recording off and on (A/B/A/B..., so a change in the machine's load hits both alike), and
measures per phase:

- ``loop_hz``: control periods per wall second (goal: ``control.rate_hz``);
- ``camera_hz``: frames perceived per wall second;
- ``frame_age_ms``: at each control period, the age of the newest perceived frame on the loop's
  clock (p50, p95): what the supervisor gates on;
- ``control_ms``: wall time of one ``control_once`` (p50, p99), and ``perceive_ms`` of one
  ``perceive_once``: the loop's own cost of handing items to the recorder shows here.

Also the recorder's drops, messages and bytes per second. Prints one JSON object.

    python3 bench/bench_recording.py --phase-s 10 --phases 4
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("USVDASH_RECORDING__ENABLED", "false")  # the bench switches it per phase

from usvdash.config import load_settings  # noqa: E402
from usvdash.live import LiveLoop  # noqa: E402
from usvdash.pipeline.trackers import available  # noqa: E402
from usvdash.types import Box  # noqa: E402


def _pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    values = sorted(values)
    return values[min(len(values) - 1, int(round(q * (len(values) - 1))))]


class Probe:
    """Wraps the loop's two steps to time them and sample the frame age at each control period."""

    def __init__(self, loop: LiveLoop) -> None:
        self.lock = threading.Lock()
        self.reset()
        control, perceive = loop.core.control_once, loop.core.perceive_once  # what the threads call

        def control_once(dt_s: float) -> Any:
            t0 = time.perf_counter()
            out = control(dt_s)
            dt = time.perf_counter() - t0
            age = loop.core.health(loop.backend.now_s()).frame_age_s
            with self.lock:
                self.control_ms.append(dt * 1e3)
                if age is not None:
                    self.age_ms.append(age * 1e3)
            return out

        def perceive_once() -> Any:
            t0 = time.perf_counter()
            out = perceive()
            if out is not None:
                with self.lock:
                    self.perceive_ms.append((time.perf_counter() - t0) * 1e3)
            return out

        loop.core.control_once = control_once  # type: ignore[method-assign]
        loop.core.perceive_once = perceive_once  # type: ignore[method-assign]

    def reset(self) -> None:
        with self.lock:
            self.control_ms: list[float] = []
            self.perceive_ms: list[float] = []
            self.age_ms: list[float] = []

    def take(self) -> tuple[list[float], list[float], list[float]]:
        with self.lock:
            out = (self.control_ms, self.perceive_ms, self.age_ms)
        self.reset()
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phase-s", type=float, default=10.0, help="wall seconds per phase")
    ap.add_argument("--phases", type=int, default=4, help="phases in all (off, on, off, on, ...)")
    ap.add_argument("--tracker", default=None, help="default: nanotrack if ready, else csrt")
    args = ap.parse_args()
    ready = available()
    tracker = args.tracker or ("nanotrack" if ready.get("nanotrack") is None else "csrt")
    folder = Path(tempfile.mkdtemp(prefix="usvdash-bench-rec-"))
    settings = load_settings(None, **{"api.enable_viser": False, "sim.sea.state": "calm",
                                "pipeline.tracker": tracker, "recording.folder": str(folder)})
    loop = LiveLoop(settings)
    probe = Probe(loop)
    loop.start()
    deadline = time.monotonic() + 30
    while loop.frame_size() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    truth = loop.truth()
    if truth["box"] is not None:
        loop.select_target("bench", Box(*truth["box"]))
    time.sleep(2.0)  # warm-up
    phases: list[dict[str, Any]] = []
    for i in range(args.phases):
        recording = i % 2 == 1
        rec = loop.start_recording("bench") if recording else None
        probe.take()
        t0 = time.monotonic()
        time.sleep(args.phase_s)
        wall_s = time.monotonic() - t0
        control_ms, perceive_ms, age_ms = probe.take()
        phase: dict[str, Any] = {
            "recording": recording,
            "loop_hz": round(len(control_ms) / wall_s, 2),
            "camera_hz": round(len(perceive_ms) / wall_s, 2),
            "frame_age_ms_p50": round(_pct(age_ms, 0.5), 2),
            "frame_age_ms_p95": round(_pct(age_ms, 0.95), 2),
            "control_ms_p50": round(_pct(control_ms, 0.5), 3),
            "control_ms_p99": round(_pct(control_ms, 0.99), 3),
            "perceive_ms_p50": round(_pct(perceive_ms, 0.5), 2),
            "perceive_ms_p95": round(_pct(perceive_ms, 0.95), 2),
        }
        if rec is not None:
            loop.core.recorder = None  # the loop stops handing it items; then it finishes its file
            rec.close()
            s = rec.stats()
            phase.update(messages_per_s=round(s.messages / wall_s, 1), mbytes_per_s=round(s.bytes / wall_s / 1e6, 2),
                         dropped=s.dropped_total, offered=sum(s.offered.values()))
        phases.append(phase)
    loop.stop()

    def mean(key: str, on: bool) -> float:
        return round(statistics.fmean(p[key] for p in phases if p["recording"] == on), 3)

    keys = ("loop_hz", "camera_hz", "frame_age_ms_p50", "frame_age_ms_p95", "control_ms_p50", "control_ms_p99",
            "perceive_ms_p50")
    print(json.dumps({
        "bench": "recording_overhead", "tracker": tracker, "phase_s": args.phase_s, "phases": phases,
        "off": {k: mean(k, False) for k in keys}, "on": {k: mean(k, True) for k in keys},
        "control_rate_hz": settings.control.rate_hz, "camera_fps": settings.sim.camera.fps,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_avg_1m": round(os.getloadavg()[0], 2)},
    }, indent=2))


if __name__ == "__main__":
    main()
