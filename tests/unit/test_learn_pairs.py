"""The training-pair sampler and the data-source specs (no torch needed)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from usvdash.bench.datasets import load_dataset
from usvdash.errors import ConfigError
from usvdash.learn.pairs import PairConfig, PairSampler, context_side
from usvdash.learn.sources import FolderSpec, SynthSpec, parse_spec, synth_command

STILL = PairConfig(scale_jitter=0.0, stretch=0.0, shift_px=0.0, template_jitter=0.0, color_prob=0.0,
                   gray_prob=0.0, blur_prob=0.0)


@pytest.fixture(scope="module")
def seqs(rendered_sequences: Path) -> list:
    return list(load_dataset(rendered_sequences, "got10k").sequences)


def test_crops_are_centred_on_the_target_without_jitter(seqs: list) -> None:
    sampler = PairSampler(seqs, STILL, seed=1)
    for i in range(6):
        p = sampler.pair(0, i)
        assert p.z.shape == (127, 127, 3) and p.x.shape == (255, 255, 3) and p.x.dtype == np.uint8
        np.testing.assert_allclose(p.box_x[:2], [127.0, 127.0], atol=1e-9)
        np.testing.assert_allclose(p.box_z[:2], [63.0, 63.0], atol=1e-9)
        seq = next(s for s in seqs if s.name == p.sequence)
        w, h = seq.gt[p.frames[1], 2:]
        # the search side is s_z * 255 / 127, so the box fills w / s_z of the template crop's 127 px
        np.testing.assert_allclose(p.box_x[2], w * 127 / context_side(w, h, 0.5), rtol=1e-9)
        assert abs(p.frames[0] - p.frames[1]) <= STILL.max_gap_frames


def test_jitter_stays_within_its_bounds(seqs: list) -> None:
    cfg = PairConfig(shift_px=24.0, scale_jitter=0.15, stretch=0.05)
    sampler = PairSampler(seqs, cfg, seed=2)
    offsets, scales = [], []
    for i in range(40):
        p = sampler.pair(3, i)
        seq = next(s for s in seqs if s.name == p.sequence)
        w, h = seq.gt[p.frames[1], 2:]
        offsets.append(np.abs(p.box_x[:2] - 127.0).max())
        scales.append(p.box_x[2] / (w * 127 / context_side(w, h, 0.5)))
    assert max(offsets) <= 24.0 + 1e-9 and max(offsets) > 4.0  # it does move, never further
    bound = math.exp(0.15 + 0.05)
    assert 1 / bound - 1e-9 <= min(scales) and max(scales) <= bound + 1e-9
    assert max(scales) / min(scales) > 1.05


def test_same_seed_same_pairs_other_seed_other_pairs(seqs: list) -> None:
    a, b, c = (PairSampler(seqs, seed=s) for s in (7, 7, 8))
    for i in range(3):
        pa, pb, pc = a.pair(1, i), b.pair(1, i), c.pair(1, i)
        assert np.array_equal(pa.x, pb.x) and np.array_equal(pa.z, pb.z) and np.array_equal(pa.box_x, pb.box_x)
        assert not np.array_equal(pa.x, pc.x)
    assert not np.array_equal(a.pair(1, 0).x, a.pair(2, 0).x)


def test_spec_parsing() -> None:
    spec = parse_spec("synth:sequences=12,seed=3,frames=40,sea=rough,visibility=fog,distractors=2")
    assert spec == SynthSpec(12, 3, 40, "rough", "fog", 2)
    cmd = synth_command(spec, Path("out"))
    assert cmd[2:5] == ["usvdash", "dataset", "synth"] and "--sea" in cmd and cmd[cmd.index("--sea") + 1] == "rough"
    assert parse_spec("otb:/data/seqs") == FolderSpec(Path("/data/seqs"), "otb")
    assert parse_spec("some/folder") == FolderSpec(Path("some/folder"))


@pytest.mark.parametrize(("text", "field"), [
    ("synth:sequences=abc,seed=1", "'sequences' must be an integer"),
    ("synth:sequences=3", "'seed' is needed"),
    ("synth:sequences=3,seed=1,waves=9", "'waves' unknown"),
    ("synth:sequences=3,seed=1,sea=tsunami", "'sea' must be one of calm, moderate, rough"),
    ("synth:sequences=0,seed=1", "'sequences' must be in 1..10000"),
    ("synth:sequences=3,seed=1,frames", "'frames' must be key=value"),
    ("otb:", "needs a folder path"),
    ("kitti:/x", "source kind 'kitti' unknown"),
])
def test_spec_errors_name_the_field(text: str, field: str) -> None:
    with pytest.raises(ConfigError, match=field.replace("(", r"\(")):
        parse_spec(text)


def test_sampler_refuses_sequences_without_a_visible_target(seqs: list) -> None:
    from usvdash.bench.datasets import Sequence

    seq = seqs[0]
    hidden = Sequence(seq.name, seq.frames, seq.gt, np.zeros(len(seq), bool))
    with pytest.raises(ConfigError, match="no sequence has a frame with a visible target"):
        PairSampler([hidden])
