"""A recording as benchmark sequences in the OTB layout: ``<name>/img/0001.jpg`` + ``groundtruth_rect.txt``.

One sequence per operator pick (a frame where the tracker was initialised), up to the frame before
the next pick or until the target was cleared. The JPEGs are written as recorded (not re-encoded).
Rows of ``groundtruth_rect.txt``: the first is the operator's pick (what the tracker started from,
so ``usvdash bench`` starts every tracker from it), the others are the simulator's ground truth
when the recording has it, else the recorded tracker's boxes: labels to be checked and corrected
by hand before a real run counts as a benchmark sequence (``meta.json`` says which). A frame with
neither is ``0,0,0,0`` (invalid: it fails in the metrics, as OTB's absent frames do).
Also written: ``tracker_boxes.txt`` (the recorded tracker's boxes, pytracking's result format).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from usvdash.errors import ConfigError
from usvdash.recording.reader import RecordedFrame, Recording, open_recording


@dataclass(frozen=True)
class ExportedSequence:
    path: Path
    frames: int
    labels: str
    """``simulator truth`` or ``recorded tracker (check before use)``."""


def _segments(frames: list[RecordedFrame]) -> list[list[RecordedFrame]]:
    segments: list[list[RecordedFrame]] = []
    current: list[RecordedFrame] | None = None
    for f in frames:
        if f.record.init_box is not None:
            current = [f]
            segments.append(current)
        elif current is not None:
            if f.record.track_state == "none":  # the target was cleared
                current = None
            else:
                current.append(f)
    return segments


def _row(box: list[float] | None) -> str:
    return ",".join(f"{v:.2f}" for v in (box or [0.0, 0.0, 0.0, 0.0]))


def export_otb(recording: str | Path | Recording, out_dir: Path, *, name: str | None = None,
               progress: Callable[[int, int], object] | None = None) -> list[ExportedSequence]:
    """Write the recording's picks as OTB sequences under ``out_dir``; returns what was written.

    ``progress(frames_done, frames_total)`` is called after each frame written (the CLI's bar).

    Raises:
        ConfigError: the recording has no frame where the operator picked a target.
    """
    rec = recording if isinstance(recording, Recording) else open_recording(recording)
    segments = _segments(rec.frames)
    if not segments:
        raise ConfigError(f"recording '{rec.path}' has no frame where a target was picked: nothing to export")
    stem = name or rec.path.stem
    out: list[ExportedSequence] = []
    total, done = sum(len(seg) for seg in segments), 0
    for k, seg in enumerate(segments, start=1):
        seq_dir = Path(out_dir) / (stem if len(segments) == 1 else f"{stem}-{k}")
        img = seq_dir / "img"
        img.mkdir(parents=True, exist_ok=True)
        has_truth = any(f.record.truth_box is not None for f in seg)
        gt_rows, tracker_rows = [], []
        for i, f in enumerate(seg, start=1):
            (img / f"{i:04d}.jpg").write_bytes(f.jpeg)
            r = f.record
            if i == 1:
                gt_rows.append(_row(r.init_box))
            else:
                gt_rows.append(_row(r.truth_box if has_truth else r.box))
            tracker_rows.append(_row(r.box))
            done += 1
            if progress is not None:
                progress(done, total)
        (seq_dir / "groundtruth_rect.txt").write_text("\n".join(gt_rows) + "\n")
        (seq_dir / "tracker_boxes.txt").write_text("\n".join(tracker_rows) + "\n")
        labels = "simulator truth" if has_truth else "recorded tracker (check before use)"
        (seq_dir / "meta.json").write_text(json.dumps({
            "recording": str(rec.path), "first_seq": seg[0].record.seq, "first_t_s": seg[0].t_s,
            "frames": len(seg), "tracker": seg[0].record.tracker, "labels": labels,
            "first_row": "the operator's pick"}, indent=2) + "\n")
        out.append(ExportedSequence(seq_dir, len(seg), labels))
    return out
