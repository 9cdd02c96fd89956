"""The raw result files, in pytracking's text format, so any tool's results can be scored.

Layout under ``DIR/results/<tracker>/``:
  ``<seq>.txt``         one ``x,y,w,h`` per frame (comma; tab and space are read too);
                        a frame without an estimate is ``0,0,0,0``
  ``<seq>_time.txt``    seconds per frame, one per line (frame 0 = the init call)
  ``<seq>.failed.txt``  the traceback when the tracker crashed on that sequence
Files are written to a temporary name and renamed, so an interrupted run never leaves a
half-written result that a resumed run would take as finished.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from usvdash.bench.datasets import read_boxes
from usvdash.errors import ConfigError


def tracker_dir(results_root: Path, tracker: str) -> Path:
    return results_root / tracker


def box_file(results_root: Path, tracker: str, seq: str) -> Path:
    return results_root / tracker / f"{seq}.txt"


def time_file(results_root: Path, tracker: str, seq: str) -> Path:
    return results_root / tracker / f"{seq}_time.txt"


def score_file(results_root: Path, tracker: str, seq: str) -> Path:
    return results_root / tracker / f"{seq}_score.txt"


def failed_file(results_root: Path, tracker: str, seq: str) -> Path:
    return results_root / tracker / f"{seq}.failed.txt"


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_result(
    results_root: Path, tracker: str, seq: str, boxes: np.ndarray, times_s: np.ndarray,
    scores: np.ndarray | None = None,
) -> None:
    """Write boxes, per-frame times (and scores); the box file goes last (it marks the sequence finished)."""
    lines = "\n".join(",".join(f"{v:.3f}" for v in row) for row in np.asarray(boxes, dtype=np.float64))
    _write_atomic(time_file(results_root, tracker, seq), "\n".join(f"{t:.6f}" for t in times_s) + "\n")
    if scores is not None:
        _write_atomic(score_file(results_root, tracker, seq), "\n".join(f"{v:.5f}" for v in scores) + "\n")
    _write_atomic(box_file(results_root, tracker, seq), lines + "\n")
    failed_file(results_root, tracker, seq).unlink(missing_ok=True)


def write_failure(results_root: Path, tracker: str, seq: str, traceback_text: str) -> Path:
    path = failed_file(results_root, tracker, seq)
    _write_atomic(path, traceback_text)
    return path


def is_finished(results_root: Path, tracker: str, seq: str, frames: int) -> bool:
    """True when the box file exists with one row per frame (resumed runs skip such sequences)."""
    path = box_file(results_root, tracker, seq)
    if not path.is_file():
        return False
    with path.open() as fh:
        rows = sum(1 for line in fh if line.strip())
    return rows == frames


def read_boxes_file(path: Path) -> np.ndarray:
    """A result file as ``(N, 4)``; malformed lines raise ConfigError naming file and line."""
    return read_boxes(path, allow_nan=True)


def read_times(path: Path) -> np.ndarray | None:
    if not path.is_file():
        return None
    try:
        values = np.loadtxt(path, dtype=np.float64, ndmin=1, delimiter=None)
    except ValueError as exc:
        raise ConfigError(f"{path}: times must be one number per line ({exc})") from None
    return values


def list_trackers(results_root: Path) -> list[str]:
    """Tracker folders under ``results_root`` (each holds ``<seq>.txt`` files)."""
    if not results_root.is_dir():
        raise ConfigError(f"--results '{results_root}' is not a folder")
    return sorted(d.name for d in results_root.iterdir() if d.is_dir() and any(d.glob("*.txt")))
