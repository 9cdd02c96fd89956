"""Fit the score calibration tables (usvdash/pipeline/trackers/calibration.py) from saved frames.

    python3 bench/make_occlusion_set.py SYNTH SYNTH_OCC
    python3 bench/bench_loss_handling.py SYNTH_OCC --trackers nanotrack3,nanotrack,vittrack,lightfc --scores s.npz
    python3 bench/fit_calibration.py s.npz          # prints TABLES = {...} to paste, and each table's ECE

The raw scores (``raw_score``; files written before it was saved hold them as ``score``) are fitted; a trackers spec's
parameters other than ``engine`` are dropped from the table's name. A frame is a hit when
IoU > 0.5 (hidden frames: misses). Per tracker: each sequence's raw scores become relative scores
(``relative_scores``), then isotonic regression (``isotonic_fit``). Give more npz files to see
each table's ECE on them too (held-out sets); the first one is fitted.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from usvdash.bench.reliability import table
from usvdash.bench.runner import parse_tracker_spec
from usvdash.pipeline.trackers.calibration import Table, apply, isotonic_fit, relative_scores, table_key


def features(data: dict[str, np.ndarray], name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(raw scores, relative scores, hits) of tracker ``name``, sequence by sequence."""
    sel = data["tracker"] == name
    raw = data.get("raw_score", data["score"])[sel]
    seq, hits = data["sequence"][sel], data["iou"][sel] > 0.5
    rel = np.empty_like(raw)
    for k in np.unique(seq):
        rel[seq == k] = relative_scores(raw[seq == k])
    return raw, rel, hits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scores", type=Path, nargs="+", help="bench_loss_handling.py --scores files; the first is fitted")
    args = ap.parse_args()
    sets = [dict(np.load(path)) for path in args.scores]
    tables: dict[str, Table] = {}
    report: dict[str, dict[str, dict[str, object]]] = {}
    for name in sorted(set(sets[0]["tracker"].tolist())):
        raw, rel, hits = features(sets[0], name)
        if np.all(raw < 0):
            continue
        knots = isotonic_fit(rel, hits)
        tables[table_key(*parse_tracker_spec(name))] = knots
        report[name] = {}
        for path, data in zip(args.scores, sets, strict=True):
            raw, rel, hits = features(data, name)
            cal = np.array([apply(knots, s) for s in rel])
            report[name][path.name] = {"ece_raw": table(np.clip(raw, 0, 1), hits)["ece"],
                                       "ece_calibrated": table(cal, hits)["ece"], "frames": int(len(raw))}
    print("TABLES: dict[str, Table] = {")
    for name, (xs, ps) in tables.items():
        print(f'    "{name}": (\n        {xs},\n        {ps},\n    ),')
    print("}")
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
