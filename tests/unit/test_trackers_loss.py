"""The shared loss detector (rules on hand-made results) and re-acquisition on real boat1 frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.loss import LossDetector, LossParams, implausible_jump, outside_fraction
from usvdash.pipeline.trackers.quick_eval import load_otb, read_frames
from usvdash.types import Box, TrackResult

SHAPE = (480, 640, 3)
FRAME = np.zeros(SHAPE, np.uint8)


def _good(box: Box) -> TrackResult:
    return TrackResult(box, 0.9, True)


def test_low_score_for_n_frames_is_loss_and_recovery_needs_consistent_frames() -> None:
    det = LossDetector(LossParams(min_score=0.3, bad_frames=3, recover_frames=2))
    box = Box(100, 100, 40, 30)
    det.reset(box)
    for _ in range(2):
        assert not det.update(TrackResult(box, 0.1, True), FRAME)
    assert det.update(TrackResult(box, 0.1, True), FRAME) and "low score" in (det.reason or "")
    assert det.last_good_box == box
    assert det.update(_good(Box(102, 100, 40, 30)), FRAME)  # one good frame is not enough
    assert not det.update(_good(Box(104, 100, 40, 30)), FRAME)
    assert det.last_good_box == Box(104, 100, 40, 30)


def test_no_score_trackers_rely_on_ok() -> None:
    det = LossDetector(LossParams(bad_frames=2))
    det.reset(Box(10, 10, 20, 20))
    assert not det.update(TrackResult(Box(11, 10, 20, 20), -1.0, True), FRAME)
    assert not det.update(TrackResult(None, -1.0, False), FRAME)
    assert det.update(TrackResult(None, -1.0, False), FRAME)


def test_leaving_the_image_and_jumps_are_immediate_losses() -> None:
    det = LossDetector()
    det.reset(Box(600, 100, 40, 40))
    assert det.update(_good(Box(625, 100, 40, 40)), FRAME) and "left the image" in (det.reason or "")
    det.reset(Box(100, 100, 40, 40))
    assert det.update(_good(Box(300, 100, 40, 40)), FRAME) and "jump" in (det.reason or "")
    det.reset(Box(100, 100, 40, 40))
    assert det.update(_good(Box(100, 100, 120, 120)), FRAME)


def test_prediction_is_constant_velocity() -> None:
    det = LossDetector(LossParams(bad_frames=1))
    det.reset(Box(100, 100, 20, 20))
    det.update(_good(Box(104, 98, 20, 20)), FRAME)
    det.update(TrackResult(None, 0.0, False), FRAME)
    det.update(TrackResult(None, 0.0, False), FRAME)
    assert det.lost
    assert det.predicted_box() == Box(112, 94, 20, 20)


@given(st.floats(-500, 1100), st.floats(-500, 1000), st.floats(1, 400), st.floats(1, 400))
def test_outside_fraction_is_a_fraction(x: float, y: float, w: float, h: float) -> None:
    f = outside_fraction(Box(x, y, w, h), SHAPE)
    assert 0.0 <= f <= 1.0
    if 0 <= x and 0 <= y and x + w <= 640 and y + h <= 480:
        assert f < 1e-9
    if x >= 640 or y >= 480 or x + w <= 0 or y + h <= 0:
        assert f == 1.0


@given(st.floats(1, 300), st.floats(1, 300), st.floats(0.0, 0.99))
def test_small_steps_are_plausible(w: float, h: float, step: float) -> None:
    p = LossParams()
    ref = Box(100, 100, w, h)
    moved = Box(100 + step * p.max_jump * (w * h) ** 0.5, 100, w, h)
    assert not implausible_jump(moved, ref, p)


def test_bad_loss_params_are_named() -> None:
    with pytest.raises(ValueError, match="LossParams.bad_frames"):
        LossParams(bad_frames=0)


def occluded(sequence: Path) -> tuple[list[np.ndarray], np.ndarray]:
    """A real sequence's first 110 frames; frames 40-59 have the boat painted over with the water's colour."""
    paths, gt = load_otb(sequence)
    frames = list(read_frames(paths[:110]))
    water = frames[0][:, :200].reshape(-1, 3).mean(axis=0).astype(np.uint8)
    for i in range(40, 60):
        x, y, w, h = gt[i]
        frames[i][int(max(y - 0.6 * h, 0)):int(y + 1.6 * h), int(max(x - 0.6 * w, 0)):int(x + 1.6 * w)] = water
    return frames, gt[:110]


@pytest.fixture(scope="module")
def boat1_occluded(sequences_dir: Path) -> tuple[list[np.ndarray], np.ndarray]:
    return occluded(sequences_dir / "boat1")


@pytest.fixture(scope="module")
def crossing_occluded(sequences_dir: Path) -> tuple[list[np.ndarray], np.ndarray]:
    return occluded(sequences_dir / "Crossing")


@pytest.mark.parametrize("reacquire", [True, False])
def test_nanotrack3_declares_loss_and_reacquires(reacquire: bool, boat1_occluded: tuple) -> None:
    frames, gt = boat1_occluded
    tracker = make_tracker("nanotrack3", reacquire=reacquire)
    tracker.init(frames[0], Box(*gt[0]))
    lost, ious = [], []
    for i in range(1, len(frames)):
        r = tracker.update(frames[i])
        lost.append(tracker.loss.lost)  # type: ignore[attr-defined]
        ious.append(r.box.iou(Box(*gt[i])) if r.box else 0.0)
    lost_arr, iou_arr = np.array(lost), np.array(ious)
    assert not lost_arr[:38].any(), "false loss before the occlusion"
    assert lost_arr[42:58].all(), "the hidden target must be declared lost"
    if reacquire:  # the boat is back from frame 60: the widened search finds it again
        assert not lost_arr[75:].any() and iou_arr[75:].mean() > 0.7
    else:
        assert iou_arr[75:].mean() < 0.3


def test_vittrack_score_drop_is_detected(boat1_occluded: tuple) -> None:
    frames, gt = boat1_occluded
    tracker, det = make_tracker("vittrack"), LossDetector()
    tracker.init(frames[0], Box(*gt[0]))
    det.reset(Box(*gt[0]), frames[0])
    lost = [det.update(tracker.update(f), f) for f in frames[1:60]]
    assert not any(lost[:38]) and any(lost[40:58])


def _verdicts(name: str, frames: list[np.ndarray], gt: np.ndarray, **params: object) -> tuple[np.ndarray, np.ndarray]:
    """The shared detector's (default thresholds) verdicts and the box's IoU on frames 1.., as the live core runs."""
    tracker, det = make_tracker(name, **params), LossDetector()  # type: ignore[arg-type]
    tracker.init(frames[0], Box(*gt[0]))
    det.reset(Box(*gt[0]), frames[0])
    lost, ious = [], []
    for frame, truth in zip(frames[1:], gt[1:], strict=True):
        result = tracker.update(frame)
        lost.append(det.update(result, frame))
        ious.append(result.box.iou(Box(*truth)) if result.box is not None else 0.0)
    return np.array(lost), np.array(ious)


def test_the_calibrated_score_tells_the_shared_detector_what_the_raw_one_cannot(crossing_occluded: tuple) -> None:
    """Crossing with the boat painted over on frames 40-59. cv2.TrackerNano's raw score stays near 1
    there; its calibrated score (the default) drops, so the hidden boat is declared lost."""
    frames, gt = crossing_occluded
    lost, _ = _verdicts("nanotrack", frames, gt)
    assert not lost[:38].any(), "false loss before the occlusion"
    assert lost[39:59].sum() >= 15, lost[39:59]
    raw_lost, _ = _verdicts("nanotrack", frames, gt, calibrated=False)
    assert not raw_lost[39:59].any()  # what the calibration is for: the raw score never says lost


def test_a_track_left_on_the_water_stays_lost_on_the_calibrated_score(crossing_occluded: tuple) -> None:
    """LightFC stays on the water where the boat was painted over and does not find it again: the
    calibrated score keeps it lost on every such frame; the raw score let it recover while still hidden."""
    frames, gt = crossing_occluded
    lost, ious = _verdicts("lightfc", frames, gt)
    assert not lost[:38].any(), "false loss before the occlusion"
    off = np.flatnonzero(ious < 0.1)
    assert len(off) > 40 and off[0] >= 38 and lost[off[2:]].all()  # lost within 3 frames of leaving the boat
    raw_lost, raw_ious = _verdicts("lightfc", frames, gt, calibrated=False)
    assert (~raw_lost & (raw_ious < 0.1)).sum() > 30  # the raw score called the water "tracking"
