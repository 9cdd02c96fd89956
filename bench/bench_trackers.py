"""Tracker speed: JSON ms/frame (update only) per tracker at 640x480 and 1280x720, machine noted.

    python3 bench/bench_trackers.py [--frames 100] [--trackers nanotrack,vittrack] [--threads 2]

Frames are boat1 (../shared/data/sequences), or the first sequence of --sequence (any layout the
benchmark reads, e.g. ``usvdash dataset synth``'s), resized to each size; the tracker is initialised
on frame 0 from the ground truth, then update() is timed on each following frame
(``time.perf_counter``), ``--repeat`` times. Reported: median, mean and p90 ms/frame over all
runs, FPS from the median, and the best run's median (the least disturbed by other jobs).
The oracle is left out (it does no image work). Model files: $USVDASH_MODEL_DIR, else
../shared/models when the checkout has it, else the user cache, then the package.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from usvdash.bench.datasets import load_dataset
from usvdash.pipeline.trackers import available, make_tracker
from usvdash.pipeline.trackers.quick_eval import read_frames
from usvdash.types import Box

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SEQUENCE = ROOT.parent / "shared" / "data" / "sequences" / "boat1"
SIZES = [(640, 480), (1280, 720)]


def machine() -> dict[str, object]:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu, "cores": os.cpu_count(), "load_avg_1m": os.getloadavg()[0],
        "python": platform.python_version(), "opencv": cv2.__version__,
        "cv2_threads": cv2.getNumThreads(), "platform": platform.platform(),
        "load_avg_1m_end": None,
        "note": "shared 2-core machine; other jobs may run at the same time",
    }


def first_sequence(path: Path) -> tuple[list[Path], np.ndarray]:
    """Frame paths and ``N x 4`` boxes of the sequence at ``path`` (a data set: its first one)."""
    if not path.is_dir():
        raise SystemExit(f"--sequence '{path}' is not a folder; give a sequence folder "
                         "(the shared boat1, or one written by `usvdash dataset synth`)")
    seq = load_dataset(path).sequences[0]
    return list(seq.frames), seq.gt


def parse_variant(variant: str) -> tuple[str, dict[str, Any]]:
    """``"nanotrack@engine=onnxruntime"`` -> ("nanotrack", {"engine": "onnxruntime"})."""
    name, *pairs = variant.split("@")
    return name, dict(pair.split("=", 1) for pair in pairs)


def bench_one(variant: str, frames: list[np.ndarray], box: Box, repeat: int) -> dict[str, float]:
    """Update times over ``repeat`` runs; ``best_run_median_ms`` is the least disturbed run."""
    name, params = parse_variant(variant)
    times_ms: list[float] = []
    run_medians = []
    for _ in range(repeat):
        tracker = make_tracker(name, **params)
        tracker.init(frames[0], box)
        run = []
        for frame in frames[1:]:
            t0 = time.perf_counter()
            tracker.update(frame)
            run.append((time.perf_counter() - t0) * 1000.0)
        run = run[2:]  # the first updates warm caches up
        run_medians.append(statistics.median(run))
        times_ms.extend(run)
    median, best = statistics.median(times_ms), min(run_medians)
    return {
        "median_ms": round(median, 3), "mean_ms": round(statistics.fmean(times_ms), 3),
        "p90_ms": round(float(np.percentile(times_ms, 90)), 3), "fps": round(1000.0 / median, 1),
        "best_run_median_ms": round(best, 3), "best_run_fps": round(1000.0 / best, 1),
        "frames": len(times_ms), "runs": repeat,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100, help="frames per run (default 100)")
    parser.add_argument("--trackers", help="comma-separated names, a variant as name@param=value "
                        "(default: every ready one but oracle, plus nanotrack@engine=onnxruntime)")
    parser.add_argument("--sequence", type=Path, default=DEFAULT_SEQUENCE,
                        help="a sequence folder in any layout `usvdash bench` reads (a data set: its first sequence)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per tracker and size (default 3)")
    parser.add_argument("--threads", type=int, default=0, help="cv2.setNumThreads (0: OpenCV's default)")
    args = parser.parse_args(argv)
    shared_models = ROOT.parent / "shared" / "models"
    if "USVDASH_MODEL_DIR" not in os.environ and shared_models.is_dir():
        os.environ["USVDASH_MODEL_DIR"] = str(shared_models)  # the checkout's copies, as in the tests
    if args.threads:
        cv2.setNumThreads(args.threads)
    load_start = os.getloadavg()[0]
    ready = {n for n, reason in available().items() if reason is None and n != "oracle"}
    names = args.trackers.split(",") if args.trackers else sorted(ready)
    if not args.trackers and "nanotrack" in ready:
        names.insert(names.index("nanotrack") + 1, "nanotrack@engine=onnxruntime")
    paths, gt = first_sequence(args.sequence)
    paths, gt = paths[: args.frames + 1], gt[: args.frames + 1]
    first = cv2.imread(str(paths[0]))
    if first is None:
        raise SystemExit(f"cannot read {paths[0]}")
    native_h, native_w = first.shape[:2]
    results: dict[str, dict[str, dict[str, float]]] = {}
    for width, height in SIZES:
        frames = list(read_frames(paths, size=(width, height)))
        sx, sy = width / native_w, height / native_h
        box = Box(gt[0, 0] * sx, gt[0, 1] * sy, gt[0, 2] * sx, gt[0, 3] * sy)
        for name in tqdm(names, desc=f"{width}x{height}", file=sys.stderr):
            results.setdefault(name, {})[f"{width}x{height}"] = bench_one(name, frames, box, args.repeat)
    info = machine()
    info["load_avg_1m_end"] = os.getloadavg()[0]
    info["load_avg_1m"] = load_start
    print(json.dumps({"benchmark": "tracker update ms/frame", "sequence": args.sequence.name,
                      "machine": info, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
