"""Seconds to score 1,000,000 frames with usvdash.bench.metrics (goal <= 2 s); prints JSON.

1,000 sequences x 1,000 frames of noisy predictions, a few zero-size and absent frames mixed in
so every rule runs; timed from raw arrays to the summary (best of --repeat runs).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from usvdash.bench.metrics import score_sequences, summarize


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--sequence-frames", type=int, default=1_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    n, per = args.frames, args.sequence_frames
    gt = np.c_[rng.uniform(0, 1200, (n, 2)), rng.uniform(5, 200, (n, 2))]
    pred = gt + rng.normal(0, 10, (n, 4))
    pred[:, 2:] = np.abs(pred[:, 2:])
    pred[rng.random(n) < 0.01, 2] = 0.0  # zero-size predictions: reuse the previous box
    gt[rng.random(n) < 0.01] = 0.0  # absent targets
    splits = np.arange(per, n, per)
    preds, gts = np.split(pred, splits), np.split(gt, splits)
    names = [f"seq{i}" for i in range(len(gts))]
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        summary = summarize(score_sequences(names, preds, gts))
        best = min(best, time.perf_counter() - t0)
    print(json.dumps({
        "benchmark": "score_frames",
        "frames": n,
        "sequences": len(gts),
        "seconds": round(best, 4),
        "frames_per_s": round(n / best),
        "goal_s": 2.0,
        "meets_goal": best <= 2.0,
        "auc": round(summary.auc, 3),
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
    }))


if __name__ == "__main__":
    main()
