"""The shipped ``nanotrack-sea`` files: registered with their sha256, a model card, and they track.

No torch here: the tracker runs the exported ONNX pair like ``nanotrack`` runs the original.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.unit.test_trackers_reacquire import FPS, HIDDEN, boat1_lookalike  # noqa: F401 (fixture)
from usvdash.models import PACKAGED_DIR
from usvdash.pipeline.trackers import available, make_tracker, models
from usvdash.pipeline.trackers.quick_eval import load_otb, read_frames, run_sequence, success_auc
from usvdash.types import Box

SEA = ("nanotrack_sea_backbone.onnx", "nanotrack_sea_head.onnx")
BOAT1_AUC_FLOOR = {"opencv": 85.0, "onnxruntime": 84.0}
"""Measured on boat1 (all 301 frames, held out of training): 88.4 (opencv), 87.3 (onnxruntime); minus ~3."""


def test_shipped_files_match_the_registry_and_the_card() -> None:
    card = json.loads((PACKAGED_DIR / "nanotrack_sea_backbone.json").read_text())
    for name in SEA:
        digest = models.sha256_of(PACKAGED_DIR / name)
        assert digest in models.MODEL_FILES[name].sha256 and card["files"][name] == digest
        assert (PACKAGED_DIR / name).stat().st_size == models.MODEL_FILES[name].size_bytes
    assert models.MODEL_FILES["nanotrack_v2_backbone.onnx"].sha256 == (
        "530bdd0cd00f19afab79a863e71ba71e3312395a5dc9151af675082bdaaa2fc4",)  # the original is untouched
    assert (PACKAGED_DIR / "LICENSE-NanoTrack-Apache-2.0.txt").is_file()
    trained = {n for e in card["trained_on"] for n in e["sequences"]}
    validated = {n for e in card["validated_on"] for n in e["sequences"]}
    assert validated and not trained & validated
    assert available()["nanotrack-sea"] is None


@pytest.mark.parametrize("engine", ["opencv", "onnxruntime"])
def test_nanotrack_sea_tracks_boat1(sequences_dir: Path, engine: str) -> None:
    paths, gt = load_otb(sequences_dir / "boat1")
    pred = run_sequence(make_tracker("nanotrack-sea", engine=engine), list(read_frames(paths)), Box(*gt[0]))
    assert success_auc(pred, gt) > BOAT1_AUC_FLOOR[engine]


def test_loss_handling_still_works_with_the_sea_weights(boat1_lookalike: tuple) -> None:  # noqa: F811
    """nanotrack3's loss handling on the sea pair (boat1, boat hidden in frames 40-59, a copy 480 px away).

    Both v2 pairs, original and sea, slide onto the copy at frame 48 in the normal windowed search (v2's
    search crop spans ~930 px here; v3's model stays on the water). What must hold: the hidden boat is
    declared lost, and once it is back the track is on it within 1 s and stays (measured: mean IoU 0.87
    after that second; the original v2 pair: 0.40, it stays on the copy).
    """
    frames, gt, _ = boat1_lookalike
    tracker = make_tracker("nanotrack-sea")
    tracker.init(frames[0], Box(*gt[0]))
    ious, lost = [], []
    for i in range(1, len(frames)):
        result = tracker.update(frames[i])
        assert result.box is not None
        ious.append(result.box.iou(Box(*gt[i])))
        lost.append(tracker.loss.lost)  # type: ignore[attr-defined]
    back = HIDDEN.stop - 1  # index of frame 60 in ious
    assert any(lost[HIDDEN.start:back]), "the hidden boat must be declared lost"
    assert max(ious[back:back + FPS]) > 0.5, "not on the boat within 1 s of its return"
    assert np.mean(ious[back + FPS:]) > 0.7
