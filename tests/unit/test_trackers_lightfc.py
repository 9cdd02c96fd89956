"""LightFC on real frames: it follows the boat, its score drops when the target is hidden, and the
float32 rewrite of the W8A8 tracking graph decodes to the same boxes on real crops."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.lightfc import LightFc, crop_blob
from usvdash.pipeline.trackers.quick_eval import load_otb, read_frames
from usvdash.types import Box

pytestmark = pytest.mark.models


@pytest.fixture(scope="module")
def wakeboard7(sequences_dir: Path) -> tuple[list[np.ndarray], np.ndarray]:
    paths, gt = load_otb(sequences_dir / "wakeboard7")
    return list(read_frames(paths[:40])), gt[:40]


def test_follows_a_small_target_on_real_frames(wakeboard7: tuple[list[np.ndarray], np.ndarray]) -> None:
    frames, gt = wakeboard7
    tracker = make_tracker("lightfc")
    assert isinstance(tracker, LightFc)
    tracker.init(frames[0], Box(*gt[0]))
    ious = []
    for frame, truth in zip(frames[1:], gt[1:], strict=True):
        result = tracker.update(frame)
        assert result.box is not None and result.ok and 0.0 <= result.score <= 1.0
        ious.append(result.box.iou(Box(*truth)))
    assert np.mean(ious) > 0.5, f"mean IoU {np.mean(ious):.2f} on the first 40 frames of wakeboard7"


def test_score_drops_when_the_target_is_painted_over(wakeboard7: tuple[list[np.ndarray], np.ndarray]) -> None:
    frames, gt = wakeboard7
    tracker = make_tracker("lightfc")
    tracker.init(frames[0], Box(*gt[0]))
    seen = [tracker.update(f).score for f in frames[1:10]]
    hidden = []
    for frame, truth in zip(frames[10:16], gt[10:16], strict=True):
        x, y, w, h = (int(v) for v in truth)
        frame = frame.copy()
        frame[max(y - h, 0): y + 2 * h, max(x - w, 0): x + 2 * w] = frame[5:8, 5:8].mean(axis=(0, 1))
        hidden.append(tracker.update(frame).score)
    assert np.median(hidden) < 0.5 * np.median(seen), (seen, hidden)


@pytest.mark.parametrize("graph", ["fused", "float32"])
def test_rewritten_graphs_decode_like_the_published_one(graph: str, sequences_dir: Path) -> None:
    """Neither rewrite is bit-exact: the fused graph rounds once where the published one rounds
    twice (max |d score| ~0.02), the float32 one drops activation rounding (~0.03-0.07); so the
    check is on what the tracker uses, the decoded box, and on the maps' mean difference."""
    w8a8, f32 = make_tracker("lightfc", graph="w8a8"), make_tracker("lightfc", graph=graph)
    assert isinstance(w8a8, LightFc) and isinstance(f32, LightFc)
    for name in ("boat1", "wakeboard4", "Crossing"):
        paths, gt = load_otb(sequences_dir / name)
        frames = list(read_frames([paths[0], paths[5]]))
        for tracker in (w8a8, f32):
            tracker.init(frames[0], Box(*gt[0]))
        a, b = w8a8.update(frames[1]), f32.update(frames[1])
        assert a.box is not None and b.box is not None
        assert a.box.iou(b.box) > 0.85, (name, a.box, b.box)
        assert abs(a.score - b.score) < 0.08
        maps_a, maps_b = w8a8.last_maps, f32.last_maps
        assert maps_a is not None and maps_b is not None
        assert float(np.abs(maps_a[0] - maps_b[0]).mean()) < 0.01


def test_crop_is_one_warp_with_pixel_centre_mapping() -> None:
    image = np.zeros((64, 64, 3), np.uint8)
    image[16:48, 16:48] = 255  # white square, centre (32, 32) in corner coordinates
    blob = crop_blob(image, (32.0, 32.0), 32.0, 32)
    assert blob.shape == (1, 3, 32, 32) and blob.dtype == np.float32
    white = (1.0 - 0.485) / 0.229  # R channel, first plane
    assert np.allclose(blob[0, 0], white, atol=1e-4)
    padded = crop_blob(image, (0.0, 0.0), 32.0, 32)  # the top-left quarter lies outside: zero padding
    assert np.allclose(padded[0, 0, :8, :8], -0.485 / 0.229, atol=1e-4)


def test_bad_params_name_the_field() -> None:
    with pytest.raises(ConfigError, match="graph must be 'fused', 'w8a8' or 'float32'"):
        make_tracker("lightfc", graph="int4")
    with pytest.raises(ConfigError, match="template_size/search_size are fixed"):
        make_tracker("lightfc", search_size=320)
