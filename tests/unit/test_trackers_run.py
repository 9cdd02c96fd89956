"""Every tracker on frames the simulator rendered, AUC of the deep ones on real boat1 (OTB layout),
and bad input."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from usvdash.bench.datasets import load_dataset
from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import Tracker, make_tracker
from usvdash.pipeline.trackers.quick_eval import load_otb, read_frames, run_sequence, success_auc
from usvdash.types import Box, TrackResult


@pytest.fixture(scope="module")
def boat1(sequences_dir: Path) -> tuple[list[np.ndarray], np.ndarray]:
    paths, gt = load_otb(sequences_dir / "boat1")
    return list(read_frames(paths)), gt


@pytest.fixture(scope="module")
def large_boat(rendered_sequences: Path) -> tuple[list[np.ndarray], np.ndarray]:
    """The rendered boat that starts large (166 x 143 px of 640 x 480) and sails away."""
    seq = next(s for s in load_dataset(rendered_sequences, "got10k").sequences if "scale_change" in s.name)
    return list(read_frames(seq.frames)), seq.gt


def _make(name: str, gt: np.ndarray, counter: list[int]) -> Tracker:
    if name != "oracle":
        return make_tracker(name)

    def truth() -> Box:  # plays the simulator: the truth of the frame being updated
        counter[0] += 1
        return Box(*gt[counter[0]])

    return make_tracker("oracle", ground_truth=truth)


@pytest.mark.parametrize(
    "name", ["mil", "kcf", "csrt", "nanotrack", "vittrack", "nanotrack3", "lightfc", "fusion", "oracle"]
)
def test_runs_50_frames(name: str, large_boat: tuple[list[np.ndarray], np.ndarray]) -> None:
    frames, gt = large_boat[0][:50], large_boat[1][:50]
    tracker = _make(name, gt, [0])
    assert isinstance(tracker, Tracker)
    tracker.init(frames[0], Box(*gt[0]))
    ious = []
    for i in range(1, 50):
        result = tracker.update(frames[i])
        assert isinstance(result, TrackResult) and math.isfinite(result.score)
        if result.box is not None:
            assert result.box.is_finite() and result.box.w > 0 and result.box.h > 0
        ious.append(result.box.iou(Box(*gt[i])) if result.box else 0.0)
    # The boat is large and slow at first: every family should stay on it then.
    assert np.mean(ious[:10]) > 0.5, f"{name} lost the boat in the first 10 frames"
    if name == "oracle":
        assert ious == pytest.approx([1.0] * 49, abs=1e-9)  # fractional boxes: IoU to rounding


@pytest.mark.parametrize(
    ("name", "params"),
    [("nanotrack", {}), ("nanotrack", {"engine": "onnxruntime"}), ("vittrack", {}), ("nanotrack3", {})],
)
def test_deep_trackers_reach_auc_80_on_boat1(
    name: str, params: dict[str, Any], boat1: tuple[list[np.ndarray], np.ndarray]
) -> None:
    frames, gt = boat1
    assert len(frames) == 301
    pred = run_sequence(make_tracker(name, **params), frames, Box(*gt[0]))
    auc = success_auc(pred, gt)
    assert auc >= 80.0, f"{name} {params} AUC {auc:.1f} < 80 on boat1"


def test_success_auc_follows_pytracking_rules() -> None:
    gt = np.array([[10, 10, 20, 20], [10, 10, 20, 20], [12, 10, 20, 20], [0, 0, 0, 0]], float)
    perfect = gt.copy()
    # frame 3 is invalid ground truth: IoU -1 fails every threshold, even t = 0
    assert success_auc(perfect, gt) == pytest.approx(100 * (3 * 20 / 21) / 4)
    no_box = perfect.copy()
    no_box[2] = np.nan  # None -> previous prediction kept (IoU 18/22 against frame 2's truth)
    ts = np.linspace(0, 1, 21)
    expected = 100 * np.mean([(2 * (1.0 > t) + (18 * 20 / (800 - 360) > t)) / 4 for t in ts])
    assert success_auc(no_box, gt) == pytest.approx(expected)
    short = perfect[:2]  # missing frames padded with zeros, then replaced by the previous box
    assert success_auc(short, gt) == pytest.approx(success_auc(no_box, gt))
    with pytest.raises(ValueError, match="NaN"):
        success_auc(np.array([[1, 1, 1, np.nan]] * 4), gt)


@pytest.fixture(scope="module")
def frame() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 255, size=(120, 160, 3), dtype=np.uint8)


@pytest.mark.parametrize("name", ["csrt", "nanotrack", "vittrack", "nanotrack3", "lightfc", "oracle"])
@pytest.mark.parametrize(
    ("box", "match"),
    [
        (Box(150, 10, 30, 30), "outside the 160 x 120 frame"),
        (Box(-20, 10, 30, 30), "outside the 160 x 120 frame"),
        (Box(10, 10, 0, 30), "width and height must be > 0"),
        (Box(10, 10, 20, -5), "width and height must be > 0"),
        (Box(10, float("nan"), 20, 20), "must be finite"),
    ],
)
def test_bad_box_is_refused(name: str, box: Box, match: str, frame: np.ndarray) -> None:
    tracker = make_tracker(name, ground_truth=lambda: None) if name == "oracle" else make_tracker(name)
    with pytest.raises(ConfigError, match=match):
        tracker.init(frame, box)


@pytest.mark.parametrize("name", ["kcf", "nanotrack", "nanotrack3"])
def test_bad_frame_is_refused(name: str, frame: np.ndarray) -> None:
    tracker = make_tracker(name)
    box = Box(40, 40, 30, 30)
    with pytest.raises(ConfigError, match="dtype uint8"):
        tracker.init(frame.astype(np.float32), box)
    with pytest.raises(ConfigError, match="shape H x W x 3"):
        tracker.init(frame[:, :, 0], box)
    with pytest.raises(ConfigError, match="numpy array"):
        tracker.init(frame.tolist(), box)
    tracker.init(frame, box)
    with pytest.raises(ValueError, match="differs from the init frame"):
        tracker.update(frame[:100])
    with pytest.raises(ConfigError, match="shape H x W x 3"):
        tracker.update(np.zeros((120, 160, 4), np.uint8))


def test_update_before_init_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="call init"):
        make_tracker("kcf").update(np.zeros((64, 64, 3), np.uint8))


def test_nanotrack3_engines_agree(large_boat: tuple[list[np.ndarray], np.ndarray]) -> None:
    """onnxruntime and cv2.dnn run the same networks: on the same crops the maps must match."""
    from usvdash.pipeline.trackers.nanotrack3 import BACKBONE, HEAD, NanoTrack3Params, _Nets, crop

    frames, gt = large_boat
    x, y, w, h = gt[0]
    center, mean = np.array([x + w / 2, y + h / 2]), frames[0].reshape(-1, 3).mean(axis=0)
    s_z = float(np.sqrt((w + (w + h) / 2) * (h + (w + h) / 2)))  # the tracker's template side
    outs = []
    for engine in ("onnxruntime", "opencv"):
        nets = _Nets(NanoTrack3Params(engine=engine), (BACKBONE, HEAD))
        nets.set_template(crop(frames[0], center, s_z, 127, mean))
        outs.append(nets.search(crop(frames[10], center, 2 * s_z, 255, mean)))
    for a, b in zip(outs[0], outs[1], strict=True):
        assert a.shape == b.shape and np.allclose(a, b, rtol=1e-3, atol=1e-3)
