"""Loss handling on a set with hidden stretches: false-loss rate, hidden frames caught, time to re-acquire.

    python3 bench/bench_loss_handling.py DATASET [--trackers nanotrack3,nanotrack3@reacquire=false]
                                         [--fps 30] [--scores OUT.npz] [--shared-detector] [--min-score P]

DATASET: a GOT-10k-layout set with ``absence.label`` (``bench/make_occlusion_set.py``). Per tracker
spec, over all sequences: ``false_loss_rate`` = frames declared lost while the target is visible and
the box is on it (IoU > 0.5) / such frames; ``hidden_caught`` = hidden frames declared lost / hidden
frames; ``reacquire_s`` = per hidden stretch, the time from the target's return to the first frame
with IoU > 0.5 (median over stretches; ``never`` counted apart). The loss detector is the tracker's
own (``tracker.loss``) when it has one (unless ``--shared-detector``), else the shared
``LossDetector`` (its defaults, ``--min-score`` replacing the threshold), reading the tracker's
``score`` (calibrated, unless the spec says ``@calibrated=false``). ``--scores`` saves every frame's
(tracker, sequence index, score, raw score, IoU, visible) but the first, in frame order, for the
score calibration (bench/fit_calibration.py fits the raw score).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import cv2
import numpy as np

from usvdash.bench.datasets import load_dataset
from usvdash.bench.runner import registry_factory, split_tracker_specs
from usvdash.pipeline.trackers.loss import LossDetector, LossParams
from usvdash.types import Box


def run(spec: str, seq: object, *, shared: bool = False, params: LossParams | None = None) -> dict[str, np.ndarray]:
    tracker = registry_factory(spec)
    gt = seq.gt  # type: ignore[attr-defined]
    visible = seq.visible if seq.visible is not None else np.ones(len(gt), bool)  # type: ignore[attr-defined]
    frames: list[np.ndarray] = []
    for path in seq.frames:  # type: ignore[attr-defined]
        image = cv2.imread(str(path))
        if image is None:
            raise OSError(f"cannot read {path}")
        frames.append(image)
    tracker.init(frames[0], Box(*gt[0]))
    own = None if shared else getattr(tracker, "loss", None)
    detector = own if isinstance(own, LossDetector) else LossDetector(params)
    if detector is not own:
        detector.reset(Box(*gt[0]), frames[0])
    n = len(frames)
    lost, iou, score, raw_score = np.zeros(n, bool), np.ones(n), np.ones(n), np.ones(n)
    for i in range(1, n):
        result = tracker.update(frames[i])
        if detector is not own:
            detector.update(result, frames[i])
        lost[i], score[i] = detector.lost, result.score
        raw_score[i] = getattr(tracker, "raw_score", result.score)  # calibration.Calibrated keeps it
        iou[i] = result.box.iou(Box(*gt[i])) if result.box is not None and visible[i] else 0.0
    return {"lost": lost, "iou": iou, "score": score, "raw_score": raw_score, "visible": np.asarray(visible, bool)}


def summarise(runs: list[dict[str, np.ndarray]], fps: float) -> dict[str, object]:
    on_target = lost_on = hidden = caught = 0
    delays: list[float] = []
    never = 0
    for r in runs:
        vis, good = r["visible"], r["iou"] > 0.5
        on_target += int(np.sum(vis & good))
        lost_on += int(np.sum(vis & good & r["lost"]))
        hidden += int(np.sum(~vis))
        caught += int(np.sum(~vis & r["lost"]))
        back = [i for i in range(1, len(vis)) if vis[i] and not vis[i - 1]]
        for b in back:
            hits = np.flatnonzero(good[b:])
            if len(hits):
                delays.append(float(hits[0]) / fps)
            else:
                never += 1
    return {
        "false_loss_rate": round(lost_on / max(on_target, 1), 4),
        "hidden_caught": round(caught / max(hidden, 1), 4),
        "reacquire_s_median": round(statistics.median(delays), 3) if delays else None,
        "reacquire_s_max": round(max(delays), 3) if delays else None,
        "never_reacquired": never,
        "stretches": len(delays) + never,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--trackers", default="nanotrack3,nanotrack3@reacquire=false")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--scores", type=Path)
    ap.add_argument("--min-score", type=float, help="the shared detector's min_score (default LossParams')")
    ap.add_argument("--shared-detector", action="store_true",
                    help="judge every tracker by the shared LossDetector (what the live core reads), own ones too")
    args = ap.parse_args()
    seqs = load_dataset(args.dataset).sequences
    out: dict[str, object] = {}
    rows: list[tuple[str, int, float, float, float, bool]] = []
    for spec in split_tracker_specs(args.trackers):
        params = LossParams() if args.min_score is None else LossParams(min_score=args.min_score)
        runs = [run(spec, s, shared=args.shared_detector, params=params) for s in seqs]
        out[spec] = summarise(runs, args.fps)
        for k, r in enumerate(runs):
            rows += [(spec, k, float(s), float(raw), float(v), bool(b)) for s, raw, v, b in zip(
                r["score"][1:], r["raw_score"][1:], r["iou"][1:], r["visible"][1:], strict=True)]
    if args.scores:
        columns = list(zip(*rows, strict=True))
        np.savez(args.scores, tracker=np.array(columns[0]), sequence=np.array(columns[1]),
                 score=np.array(columns[2]), raw_score=np.array(columns[3]), iou=np.array(columns[4]),
                 visible=np.array(columns[5]))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
