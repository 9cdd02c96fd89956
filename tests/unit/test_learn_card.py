"""Model cards: the shipped SiamFC says what it was trained on; the bench report reads them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from usvdash.learn.card import card_path, learned_models, read_card


def test_the_shipped_siamfc_card_names_its_training_and_validation() -> None:
    from usvdash.models import PACKAGED_DIR
    from usvdash.pipeline.trackers.models import sha256_of

    cards = learned_models(["siamfc", "csrt", "no-such-tracker"])
    assert list(cards) == ["siamfc"]
    card = cards["siamfc"]
    assert card.trained_on.startswith("synth:") and "otb:" in card.validated_on
    assert not card.train_sequences & {"boat1", "boat5", "wakeboard4", "wakeboard7", "Crossing"}
    doc = json.loads((PACKAGED_DIR / "siamfc.json").read_text())
    assert doc["files"]["siamfc.onnx"] == sha256_of(PACKAGED_DIR / "siamfc.onnx")


def test_a_card_beside_a_model_parameter_is_found(tmp_path: Path) -> None:
    model = tmp_path / "mine.onnx"
    model.write_bytes(b"")
    assert card_path(f"siamfc@model={model}") is None
    (tmp_path / "mine.json").write_text(json.dumps({
        "trained_on": [{"source": "otb:seqs", "sequences": ["boat1"]}],
        "validated_on": [{"source": "otb:other", "sequences": ["Crossing"]}], "val_auc": 50.0}))
    card = read_card(card_path(f"siamfc@model={model}") or Path("missing"))
    assert card.trained_on == "otb:seqs (1 seq.)" and card.train_sequences == {"boat1"} and card.val_auc == 50.0
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="not a model card"):
        read_card(tmp_path / "bad.json")
