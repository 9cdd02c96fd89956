"""An occlusion set from a synthetic one: the target painted over for a stretch of frames, marked absent.

    python3 bench/make_occlusion_set.py SRC DST [--start 50] [--frames 30]

Copies the GOT-10k-layout set SRC (``usvdash dataset synth``) to DST; in every sequence the target's
box (grown by 60 % each side) is filled with the mean colour of the frame's top rows on frames
``start .. start + frames - 1``, and ``absence.label`` says 1 there, so the scoring knows the target
is hidden. The loss-handling figures (false-loss rate, time to re-acquire) are measured on it.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import cv2
import numpy as np


def occlude(seq: Path, start: int, frames: int) -> None:
    gt = np.loadtxt(seq / "groundtruth.txt", delimiter=",", ndmin=2)
    images = sorted(seq.glob("*.jpg"))
    absence = (seq / "absence.label").read_text().split()
    for i in range(start, min(start + frames, len(gt))):
        image = cv2.imread(str(images[i]))
        if image is None:
            raise OSError(f"cannot read {images[i]}")
        x, y, w, h = gt[i]
        colour = image[: max(image.shape[0] // 10, 1)].reshape(-1, 3).mean(axis=0)
        y0, y1 = int(max(y - 0.6 * h, 0)), int(y + 1.6 * h)
        x0, x1 = int(max(x - 0.6 * w, 0)), int(x + 1.6 * w)
        image[y0:y1, x0:x1] = colour
        cv2.imwrite(str(images[i]), image, [cv2.IMWRITE_JPEG_QUALITY, 95])
        absence[i] = "1"
    (seq / "absence.label").write_text("\n".join(absence) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    ap.add_argument("--start", type=int, default=50)
    ap.add_argument("--frames", type=int, default=30)
    args = ap.parse_args()
    shutil.copytree(args.src, args.dst)
    for seq in sorted(p for p in args.dst.iterdir() if (p / "groundtruth.txt").is_file()):
        occlude(seq, args.start, args.frames)
    print(f"occluded frames {args.start}..{args.start + args.frames - 1} in {args.dst}")


if __name__ == "__main__":
    main()
