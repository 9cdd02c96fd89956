"""The most any per-frame arbitration between trackers could score: the best member's box on every frame.

    python3 bench/fusion_bound.py RESULTS DATASET [--members lightfc,nanotrack3]

RESULTS is a ``usvdash bench`` results folder (``DIR/results``) holding each member's boxes on
DATASET. Per sequence: each member's success AUC, and the AUC of the box with the highest IoU
against the ground truth on every frame (an arbitration that always picks right, from the
members' own runs). If that bound is not 2 AUC above the best member, no arbitration of these
members meets the fusion goal. Averaging is the other way a fusion could gain: ``mean_of_agreeing``
is the AUC of the corner-wise mean of the first member's box and every other member's box that
overlaps it by ``--agree-iou`` or more. JSON out.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np

from usvdash.bench.datasets import load_dataset
from usvdash.bench.results import box_file, read_boxes_file
from usvdash.pipeline.trackers.quick_eval import iou_xywh, success_auc


def mean_of_agreeing(boxes: dict[str, np.ndarray], members: list[str], agree_iou: float) -> np.ndarray:
    """Per frame, the corner-wise mean of ``members[0]``'s box and the others' boxes that overlap it."""
    def corners(xywh: np.ndarray) -> np.ndarray:
        return np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], axis=1)

    lead = np.nan_to_num(boxes[members[0]])
    total, count = corners(lead), np.ones((len(lead), 1))
    for m in members[1:]:
        other = np.nan_to_num(boxes[m])
        agree = (np.nan_to_num(iou_xywh(other, lead), nan=0.0) >= agree_iou)[:, None]
        total, count = total + agree * corners(other), count + agree
    mean = total / count
    return np.concatenate([mean[:, :2], mean[:, 2:] - mean[:, :2]], axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--members", default="lightfc,nanotrack3", help="the first one leads the mean")
    ap.add_argument("--agree-iou", type=float, default=0.7)
    args = ap.parse_args()
    members = args.members.split(",")
    per_sequence: dict[str, dict[str, float]] = {}
    for seq in load_dataset(args.dataset).sequences:
        boxes = {m: read_boxes_file(box_file(args.results, m, seq.name))[: len(seq.gt)] for m in members}
        ious = np.stack([np.nan_to_num(iou_xywh(np.nan_to_num(boxes[m]), seq.gt), nan=0.0) for m in members])
        best = np.take_along_axis(np.stack([boxes[m] for m in members]), ious.argmax(axis=0)[None, :, None], axis=0)[0]
        mean_box = mean_of_agreeing(boxes, members, args.agree_iou)
        per_sequence[seq.name] = {**{m: success_auc(boxes[m], seq.gt) for m in members},
                                  "best_of_each_frame": success_auc(best, seq.gt),
                                  "mean_of_agreeing": success_auc(mean_box, seq.gt)}
    keys = [*members, "best_of_each_frame", "mean_of_agreeing"]
    mean = {k: round(statistics.mean(v[k] for v in per_sequence.values()), 1) for k in keys}
    rounded = {name: {k: round(v[k], 1) for k in keys} for name, v in per_sequence.items()}
    print(json.dumps({"members": members, "mean_auc": mean, "per_sequence_auc": rounded}, indent=1))


if __name__ == "__main__":
    main()
