"""An occlusion set from any annotated set: the target painted over for a stretch of frames, marked absent.

    python3 bench/make_occlusion_set.py SRC DST [--start 50] [--frames 30]

SRC is any layout the benchmark reads (``usvdash dataset synth``'s GOT-10k layout, or the shared
real sequences' OTB layout). DST is written in the GOT-10k layout: in every sequence the target's
box (grown by 60 % each side) is filled with the mean colour of the frame's top rows on frames
``start .. start + frames - 1``, and ``absence.label`` says 1 there (and wherever SRC already marks
the target absent), so the scoring knows the target is hidden. The loss-handling figures
(false-loss rate, time to re-acquire) and the score calibration are measured on such sets.
Prints one JSON line: what it wrote.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import cv2
import numpy as np

from usvdash.bench.datasets import Sequence, load_dataset


def occlude(seq: Sequence, dst: Path, start: int, frames: int) -> None:
    """Write ``seq`` into ``dst`` (GOT-10k layout) with the target hidden on ``start .. start + frames - 1``."""
    dst.mkdir(parents=True)
    n = len(seq.gt)
    absent = ~seq.visible if seq.visible is not None else np.zeros(n, bool)
    for i, path in enumerate(seq.frames[:n]):
        out = dst / f"{i + 1:08d}.jpg"
        if not start <= i < start + frames:
            shutil.copyfile(path, out)
            continue
        image = cv2.imread(str(path))
        if image is None:
            raise OSError(f"cannot read {path}")
        x, y, w, h = seq.gt[i]
        colour = image[: max(image.shape[0] // 10, 1)].reshape(-1, 3).mean(axis=0)
        y0, y1 = int(max(y - 0.6 * h, 0)), int(y + 1.6 * h)
        x0, x1 = int(max(x - 0.6 * w, 0)), int(x + 1.6 * w)
        image[y0:y1, x0:x1] = colour
        cv2.imwrite(str(out), image, [cv2.IMWRITE_JPEG_QUALITY, 95])
        absent[i] = True
    np.savetxt(dst / "groundtruth.txt", seq.gt, fmt="%.3f", delimiter=",")
    (dst / "absence.label").write_text("\n".join("1" if a else "0" for a in absent) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    ap.add_argument("--start", type=int, default=50)
    ap.add_argument("--frames", type=int, default=30)
    args = ap.parse_args()
    if args.dst.exists():
        raise SystemExit(f"{args.dst} exists; give a new folder")
    sequences = load_dataset(args.src).sequences
    for seq in sequences:
        occlude(seq, args.dst / seq.name, args.start, args.frames)
    (args.dst / "list.txt").write_text("\n".join(s.name for s in sequences) + "\n")
    print(json.dumps({"dst": str(args.dst), "sequences": len(sequences),
                      "occluded_frames": [args.start, args.start + args.frames - 1]}))


if __name__ == "__main__":
    main()
