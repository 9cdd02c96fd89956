"""LightFC on real frames: it follows the boat and its score drops when the target is hidden; the
lookup-table rewrite of the W8A8 tracking graph gives the published graph's outputs (on rendered crops:
the rewrite is exact for every int8 input, so any frames of a boat show it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from usvdash.bench.datasets import load_dataset
from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.lightfc import LightFc, crop_blob
from usvdash.pipeline.trackers.quick_eval import load_otb, read_frames
from usvdash.types import Box


@pytest.fixture(scope="module")
def wakeboard7(sequences_dir: Path) -> tuple[list[np.ndarray], np.ndarray]:
    paths, gt = load_otb(sequences_dir / "wakeboard7")
    return list(read_frames(paths[:40])), gt[:40]


def test_follows_a_small_target_on_real_frames(wakeboard7: tuple[list[np.ndarray], np.ndarray]) -> None:
    frames, gt = wakeboard7
    tracker = make_tracker("lightfc", calibrated=False)  # the family itself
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
    tracker = make_tracker("lightfc", calibrated=False)
    tracker.init(frames[0], Box(*gt[0]))
    seen = [tracker.update(f).score for f in frames[1:10]]
    hidden = []
    for frame, truth in zip(frames[10:16], gt[10:16], strict=True):
        x, y, w, h = (int(v) for v in truth)
        frame = frame.copy()
        frame[max(y - h, 0): y + 2 * h, max(x - w, 0): x + 2 * w] = frame[5:8, 5:8].mean(axis=(0, 1))
        hidden.append(tracker.update(frame).score)
    assert np.median(hidden) < 0.5 * np.median(seen), (seen, hidden)


def test_lookup_graph_gives_the_published_outputs(rendered_sequences: Path) -> None:
    """The default graph's score, size and offset maps equal the published W8A8 graph's to 1e-3
    (in fact to the bit) on search crops of four rendered sequences, the target moved off-centre included."""
    published, lookup = (make_tracker("lightfc", calibrated=False, graph=g) for g in ("w8a8", "lut"))
    assert isinstance(published, LightFc) and isinstance(lookup, LightFc)
    compared = 0
    for seq in load_dataset(rendered_sequences, "got10k").sequences:
        gt = seq.gt
        frames = list(read_frames([seq.frames[0], seq.frames[10], seq.frames[30]]))
        for tracker in (published, lookup):
            tracker.init(frames[0], Box(*gt[0]))
        for frame in frames[1:]:
            published.update(frame)
            lookup.update(frame)
            assert published.last_maps is not None and lookup.last_maps is not None
            for a, b in zip(published.last_maps, lookup.last_maps, strict=True):
                assert a.shape == b.shape and float(np.abs(a - b).max()) <= 1e-3
            compared += 1
    assert compared == 8


def test_lookup_rewrite_replaces_every_conv_activation_chain() -> None:
    from usvdash.pipeline.trackers.lightfc import TRACKING
    from usvdash.pipeline.trackers.lightfc_graph import LOOKUP_CHAINS, lookup_activations
    from usvdash.pipeline.trackers.models import model_path

    model, replaced = lookup_activations(str(model_path(TRACKING)))
    ops = [n.op_type for n in model.graph.node]
    assert replaced == LOOKUP_CHAINS == ops.count("QLinearLeakyRelu")
    assert all(n.attribute[0].f == 0.0 for n in model.graph.node if n.op_type == "QLinearLeakyRelu")
    assert ops.count("Clip") + ops.count("Relu") == 44 - LOOKUP_CHAINS  # those not between a conv and a quantise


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
    with pytest.raises(ConfigError, match="graph must be one of 'lut', 'w8a8', got 'int4'"):
        make_tracker("lightfc", graph="int4")
    with pytest.raises(ConfigError, match="template_size/search_size are fixed"):
        make_tracker("lightfc", search_size=320)
