"""Fit the score calibration tables (usvdash/pipeline/trackers/calibration.py) from saved frames.

    python3 bench/make_occlusion_set.py SYNTH SYNTH_OCC
    python3 bench/bench_loss_handling.py SYNTH_OCC --trackers nanotrack3,nanotrack,vittrack,lightfc --scores s.npz
    python3 bench/fit_calibration.py s.npz          # prints TABLES = {...} to paste, and each table's ECE

The scores must be the raw ones (run with the tables empty, or read ``raw_score``). A frame is a
hit when IoU > 0.5 (hidden frames: misses). Per tracker: isotonic regression (``isotonic_fit``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from usvdash.bench.reliability import table
from usvdash.pipeline.trackers.calibration import apply, isotonic_fit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scores", type=Path)
    args = ap.parse_args()
    data = np.load(args.scores)
    tables, report = {}, {}
    for name in sorted(set(data["tracker"].tolist())):
        sel = data["tracker"] == name
        raw, hits = data["score"][sel], data["iou"][sel] > 0.5
        if np.all(raw < 0):
            continue
        knots = isotonic_fit(raw, hits)
        tables[name.split("@reacquire")[0]] = knots
        cal = np.array([apply(knots, s) for s in raw])
        report[name] = {"ece_raw": table(np.clip(raw, 0, 1), hits)["ece"], "ece_calibrated": table(cal, hits)["ece"],
                        "frames": int(sel.sum())}
    print("TABLES: dict[str, Table] = {")
    for name, (xs, ps) in tables.items():
        print(f'    "{name}": (\n        {xs},\n        {ps},\n    ),')
    print("}")
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
