"""``usvdash train``: split.json, checkpoints, curves, the exported model and its card; --resume."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from usvdash.cli import main

VAL = "usvsim_0002_moderate"
"""The rendered sequence that validates: a folder source beside the synthetic one made on the fly."""


def _args(out: Path, rendered_sequences: Path, epochs: int) -> list[str]:
    return ["train", "siamfc", "--data", "synth:sequences=2,seed=5,frames=6,width=320,height=240",
            "--val", f"got10k:{rendered_sequences / VAL}", "--out", str(out), "--epochs", str(epochs),
            "--pairs-per-epoch", "4", "--batch-size", "2", "--val-max-frames", "3", "--seed", "3",
            "--param", "width=0.25", "--param", "instance_px=159", "--no-progress"]


def test_train_writes_split_checkpoints_curves_and_resumes(tmp_path: Path, rendered_sequences: Path) -> None:
    pytest.importorskip("torch")
    import onnxruntime  # noqa: F401  (the export is checked by loading it)

    from usvdash.pipeline.trackers.siamfc import make_siamfc

    out = tmp_path / "run"
    assert main(_args(out, rendered_sequences, 1)) == 0
    split = json.loads((out / "split.json").read_text())
    assert split["train"][0]["source"].startswith("synth:sequences=2,seed=5")
    assert len(split["train"][0]["sequences"]) == 2
    assert split["val"] == [{"source": f"got10k:{VAL}", "sequences": [VAL]}]
    for name in ("checkpoints/last.pt", "checkpoints/epoch_001.pt", "loss.png", "val_auc.png", "history.json",
                 "export/siamfc.onnx", "export/siamfc.json"):
        assert (out / name).is_file(), name
    first = json.loads((out / "history.json").read_text())
    assert len(first["epochs"]) == 1 and len(first["step_loss"]) == 2

    again = tmp_path / "again"  # same seed on the CPU: the same losses
    assert main(_args(again, rendered_sequences, 1)) == 0
    assert json.loads((again / "history.json").read_text())["step_loss"] == first["step_loss"]

    assert main([*_args(out, rendered_sequences, 2), "--resume"]) == 0
    history = json.loads((out / "history.json").read_text())
    assert [e["epoch"] for e in history["epochs"]] == [1, 2]
    assert history["step_loss"][:2] == first["step_loss"] and len(history["step_loss"]) == 4
    assert (out / "checkpoints/epoch_002.pt").is_file()
    card = json.loads((out / "export/siamfc.json").read_text())
    assert card["epochs_trained"] == 2 and card["validated_on"][0]["sequences"] == [VAL]
    assert make_siamfc(model=str(out / "export/siamfc.onnx")) is not None


def test_train_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                      capsys: pytest.CaptureFixture[str]) -> None:
    from usvdash.learn import train_cli

    assert main(["train", "yolo", "--data", "x", "--out", str(tmp_path)]) == 2
    assert re.search(r"trainable model 'yolo' unknown; choose one of: .*siamfc", capsys.readouterr().err)
    assert main(["train", "siamfc", "--data", "synth:sequences=2", "--out", str(tmp_path)]) == 2
    assert "field 'seed' is needed" in capsys.readouterr().err
    monkeypatch.setattr(train_cli, "torch_installed", lambda: False)
    assert main(["train", "siamfc", "--data", "x", "--out", str(tmp_path)]) == 2
    assert "pip install 'usvdash[train]'" in capsys.readouterr().err
