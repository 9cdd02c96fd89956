"""Tracker speed as a ratio to cv2.TrackerNano, measured in lockstep on a shared CPU (JSON out).

    python3 bench/bench_speed_ratio.py [--trackers lightfc lightfc@threads=2 nanotrack3] [--frames 150]
                                       [--repeat 3] [--sequence PATH] [--size 1280x720]

Every tracker (and ``nanotrack``, the reference) is initialised on frame 0 of the sequence; then, frame by
frame, each one's ``update()`` is timed in turn (the order rotates every frame), so all of them see the
same load from other jobs. Per repeat: the median ms/frame of each; ``ratio = median_ms(nanotrack) /
median_ms(tracker)`` (> 1: faster than TrackerNano); reported: the median over repeats, the machine's
1-minute load average before and after. Tracker specs take parameters: ``name@key=value,...``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import cv2
import numpy as np
from bench_trackers import first_sequence  # bench/ (scripts run from this folder)

from usvdash.bench.runner import registry_factory
from usvdash.pipeline.trackers.quick_eval import read_frames
from usvdash.types import Box

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SEQUENCE = ROOT.parent / "shared" / "data" / "sequences" / "boat1"
REFERENCE = "nanotrack"


def one_repeat(specs: list[str], frames: list[np.ndarray], box: Box) -> dict[str, float]:
    trackers = {s: registry_factory(s) for s in specs}
    for t in trackers.values():
        t.init(frames[0], box)
    times: dict[str, list[float]] = {s: [] for s in specs}
    for i, frame in enumerate(frames[1:]):
        order = specs[i % len(specs):] + specs[:i % len(specs)]
        for s in order:
            t0 = time.perf_counter()
            trackers[s].update(frame)
            times[s].append(time.perf_counter() - t0)
    return {s: 1000.0 * statistics.median(v) for s, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trackers", nargs="+",
                    default=["lightfc", "lightfc@graph=w8a8", "lightfc@threads=2", "nanotrack3"],
                    help="tracker specs (name@key=value,...), space-separated")
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sequence", type=Path, default=DEFAULT_SEQUENCE,
                    help="a sequence folder in any layout `usvdash bench` reads (default: the shared boat1)")
    ap.add_argument("--size", default="1280x720")
    args = ap.parse_args()
    shared_models = ROOT.parent / "shared" / "models"
    if "USVDASH_MODEL_DIR" not in os.environ and shared_models.is_dir():
        os.environ["USVDASH_MODEL_DIR"] = str(shared_models)  # the checkout's copies, else the packaged ones
    width, height = (int(v) for v in args.size.split("x"))
    paths, gt = first_sequence(args.sequence)
    frames = list(read_frames(paths[: args.frames]))
    sx, sy = width / frames[0].shape[1], height / frames[0].shape[0]
    frames = [cv2.resize(f, (width, height), interpolation=cv2.INTER_AREA) for f in frames]
    x, y, w, h = gt[0]
    box = Box(float(x * sx), float(y * sy), float(w * sx), float(h * sy))
    specs = [REFERENCE] + [s for s in args.trackers if s != REFERENCE]
    load_before = os.getloadavg()[0]
    runs = [one_repeat(specs, frames, box) for _ in range(args.repeat)]
    out = {
        "sequence": args.sequence.name, "size": args.size, "frames": len(frames), "repeat": args.repeat,
        "cores": os.cpu_count(), "load_avg_1m_before": load_before, "load_avg_1m_after": os.getloadavg()[0],
        "trackers": {
            s: {
                "median_ms": round(statistics.median(r[s] for r in runs), 2),
                "ratio_to_nanotrack": round(statistics.median(r[REFERENCE] / r[s] for r in runs), 3),
            }
            for s in specs
        },
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
