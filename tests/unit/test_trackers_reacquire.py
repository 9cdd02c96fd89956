"""The re-acquisition safeguards on real frames (boat1, the boat painted over in frames 40-59).

- A confident look-alike (a copy of the boat, pasted 480 px to the right while the boat is hidden)
  must not pull the track: the motion gate refuses it. (Before the verification, nanotrack3 jumped
  onto it: IoU 0.92 with the copy.)
- When the boat comes back (frame 60), the track is on it again within 1 s (30 frames at 30 fps).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.quick_eval import load_otb, read_frames
from usvdash.pipeline.trackers.reacquire import ReacquireParams, Reacquirer
from usvdash.types import Box

HIDDEN = range(40, 60)
FPS = 30
LOOKALIKE_SHIFT_PX = 480


@pytest.fixture(scope="module")
def boat1_lookalike(sequences_dir: Path) -> tuple[list[np.ndarray], np.ndarray, Box]:
    paths, gt = load_otb(sequences_dir / "boat1")
    frames = list(read_frames(paths[:100]))
    water = frames[0][:, :200].reshape(-1, 3).mean(axis=0).astype(np.uint8)
    x0, y0, w0, h0 = (int(v) for v in gt[HIDDEN.start - 1])
    boat = frames[HIDDEN.start - 1][y0:y0 + h0, x0:x0 + w0].copy()
    lookalike = Box(x0 + LOOKALIKE_SHIFT_PX, y0, w0, h0)
    for i in HIDDEN:
        x, y, w, h = gt[i]
        frames[i][int(max(y - 0.6 * h, 0)):int(y + 1.6 * h), int(max(x - 0.6 * w, 0)):int(x + 1.6 * w)] = water
        frames[i][y0:y0 + h0, x0 + LOOKALIKE_SHIFT_PX:x0 + LOOKALIKE_SHIFT_PX + w0] = boat
    return frames, gt[:100], lookalike


def test_lookalike_while_hidden_does_not_move_the_track(boat1_lookalike: tuple) -> None:
    frames, gt, lookalike = boat1_lookalike
    tracker = make_tracker("nanotrack3")
    tracker.init(frames[0], Box(*gt[0]))
    reasons, overlap, lost = set(), [], []
    for i in range(1, HIDDEN.stop):
        result = tracker.update(frames[i])
        assert result.box is not None
        overlap.append(result.box.iou(lookalike))
        lost.append(tracker.loss.lost)  # type: ignore[attr-defined]
        reasons.add(tracker.reacquirer.last_reason)  # type: ignore[attr-defined]
    assert any(lost[HIDDEN.start:]), "the hidden boat must be declared lost"
    assert max(overlap) < 0.1, f"the track moved onto the look-alike (IoU {max(overlap):.2f})"
    assert "outside the motion gate" in reasons, reasons
    assert tracker.reacquired == 0  # type: ignore[attr-defined]


def test_target_back_is_reacquired_within_one_second(boat1_lookalike: tuple) -> None:
    frames, gt, _ = boat1_lookalike
    tracker = make_tracker("nanotrack3")
    tracker.init(frames[0], Box(*gt[0]))
    ious, lost = [], []
    for i in range(1, len(frames)):
        result = tracker.update(frames[i])
        ious.append(result.box.iou(Box(*gt[i])) if result.box else 0.0)
        lost.append(tracker.loss.lost)  # type: ignore[attr-defined]
    back = HIDDEN.stop - 1  # index into ious/lost of frame 60
    window = slice(back, back + FPS)
    assert any(lost[HIDDEN.start:HIDDEN.stop - 1])
    assert not all(lost[window]), "still lost 1 s after the boat came back"
    first_on = back + int(np.argmax(np.array(ious[window]) > 0.5))
    assert ious[first_on] > 0.5 and first_on - back < FPS
    assert np.mean(ious[back + FPS:]) > 0.7


def test_reacquire_off_reports_the_same_boxes_until_a_candidate_is_verified(boat1_lookalike: tuple) -> None:
    """While unverified the normal search goes on: on and off give identical boxes up to frame 59."""
    frames, gt, _ = boat1_lookalike
    runs = []
    for reacquire in (True, False):
        tracker = make_tracker("nanotrack3", reacquire=reacquire)
        tracker.init(frames[0], Box(*gt[0]))
        runs.append([tracker.update(f).box for f in frames[1:HIDDEN.stop]])
    assert runs[0] == runs[1]


def test_verify_needs_agreement_over_frames() -> None:
    frame = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    target = Box(60, 40, 20, 20)
    r = Reacquirer(ReacquireParams(confirm_frames=3, min_appearance=0.9))
    r.reset(frame, target)
    track = Box(0, 0, 20, 20)
    for expected in (False, False, True):
        assert r.verify(frame, target, 0.95, track, 0.3, target, 5) is expected
    far = Box(130, 90, 20, 20)  # same score, far from the prediction
    assert not r.verify(frame, far, 0.95, track, 0.3, target, 5) and r.last_reason == "outside the motion gate"
    assert not r.verify(frame, target, 0.95, target, 0.3, target, 5)
    assert r.last_reason == "the normal track already covers it"
    with pytest.raises(ValueError, match="ReacquireParams.confirm_frames must be >= 1"):
        ReacquireParams(confirm_frames=0)
