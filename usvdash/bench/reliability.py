"""Reliability of the trackers' scores: does ``score`` mean P(IoU > 0.5)? (reads ``<seq>_score.txt``).

For each tracker with score files, frames 1.. of every sequence are put in 10 equal-width score bins;
per bin: the mean score and the hit rate ``#{IoU > 0.5} / n`` (hidden frames count as misses).
Expected calibration error ``ECE = sum_b (n_b / N) |hit_b - score_b|``. Trackers without a
confidence (score -1) are left out. Plot: hit rate against mean score, with the diagonal.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from usvdash.bench import results as rf
from usvdash.bench.datasets import Sequence as Seq
from usvdash.bench.metrics import iou as iou_xywh

BINS = 10


def collect(results_root: Path, seqs: Sequence[Seq], tracker: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(scores, hits) over frames 1.. of the sequences that have a score file, or None."""
    scores, hits = [], []
    for seq in seqs:
        path = rf.score_file(results_root, tracker, seq.name)
        box_path = rf.box_file(results_root, tracker, seq.name)
        if not path.is_file() or not box_path.is_file():
            continue
        s = np.loadtxt(path, ndmin=1)
        boxes = rf.read_boxes_file(box_path)
        n = min(len(s), len(boxes), len(seq.gt))
        valid = seq.visible[:n] if seq.visible is not None else np.ones(n, bool)
        iou = np.where(valid, iou_xywh(np.nan_to_num(boxes[:n]), seq.gt[:n]), 0.0)
        scores.append(s[1:n])
        hits.append(iou[1:n] > 0.5)
    if not scores:
        return None
    s_all, h_all = np.concatenate(scores), np.concatenate(hits)
    if np.all(s_all < 0):
        return None
    return s_all, h_all


def table(scores: np.ndarray, hits: np.ndarray) -> dict[str, object]:
    edges = np.linspace(0.0, 1.0, BINS + 1)
    idx = np.clip(np.digitize(np.clip(scores, 0.0, 1.0), edges) - 1, 0, BINS - 1)
    rows, ece = [], 0.0
    for b in range(BINS):
        sel = idx == b
        if not sel.any():
            continue
        mean_s, hit = float(scores[sel].mean()), float(hits[sel].mean())
        rows.append({"bin": [float(edges[b]), float(edges[b + 1])], "n": int(sel.sum()),
                     "mean_score": round(mean_s, 4), "hit_rate": round(hit, 4)})
        ece += sel.mean() * abs(hit - mean_s)
    return {"ece": round(float(ece), 4), "frames": int(len(scores)), "bins": rows}


def write(results_root: Path, seqs: Sequence[Seq], trackers: Sequence[str], out_dir: Path) -> str:
    """Write reliability.json and reliability.png; returns the report's markdown section ('' if no scores)."""
    tables = {}
    for tracker in trackers:
        data = collect(results_root, seqs, tracker)
        if data is not None:
            tables[tracker] = table(*data)
    if not tables:
        return ""
    (out_dir / "reliability.json").write_text(json.dumps(tables, indent=1) + "\n")
    from matplotlib.figure import Figure

    # one panel per tracker; a bin's marker area is its share of the frames, so a bin of three
    # frames far off the diagonal does not look like a miscalibration
    cols = min(len(tables), 4)
    rows = -(-len(tables) // cols)
    # constrained layout keeps each two-line panel title clear of the row above and of the suptitle
    fig = Figure(figsize=(2.6 * cols, 2.8 * rows + 0.5), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    for ax, (name, t) in zip(axes.flat, tables.items(), strict=False):
        bins = t["bins"]
        assert isinstance(bins, list)
        x, y = [b["mean_score"] for b in bins], [b["hit_rate"] for b in bins]
        frames = max(sum(b["n"] for b in bins), 1)
        ax.plot([0, 1], [0, 1], "k:", lw=1)
        ax.plot(x, y, "-", color="C0", lw=0.8, alpha=0.5)
        ax.scatter(x, y, s=[6 + 300 * b["n"] / frames for b in bins], color="C0", alpha=0.8)
        label = name.replace("@", "\n@", 1)  # "nanotrack@engine=onnxruntime" is wider than a panel
        ax.set_title(f"{label}\nECE {t['ece']:.3f}, {frames} frames", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
    for k in range(len(tables), rows * cols):  # an empty panel: the one above it shows the x axis
        axes.flat[k].set_visible(False)
        axes.flat[k - cols].xaxis.set_tick_params(labelbottom=True)
        axes.flat[k - cols].set_xlabel("score", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("score", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("fraction IoU > 0.5", fontsize=8)
    fig.suptitle("Score reliability (dotted: a calibrated score; marker area: frames in the bin)", fontsize=9)
    fig.savefig(out_dir / "reliability.png", dpi=110, bbox_inches="tight")
    lines = ["## Score reliability", "", "| Tracker | ECE | frames |", "|---|---|---|"]
    lines += [f"| {n} | {t['ece']:.3f} | {t['frames']} |" for n, t in tables.items()]
    return "\n".join(lines + ["", "![reliability](reliability.png)", ""])
