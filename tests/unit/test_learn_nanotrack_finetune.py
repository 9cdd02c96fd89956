"""Fine-tuning NanoTrack v2: the labels' geometry, and training steps on a tiny rendered set (seconds)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from usvdash.bench.datasets import load_dataset  # noqa: E402
from usvdash.errors import ConfigError  # noqa: E402
from usvdash.learn.nanotrack_finetune import SEA_FILES, grid_points, targets, train_params, trainable  # noqa: E402
from usvdash.learn.nanotrack_torch import from_onnx  # noqa: E402
from usvdash.learn.pairs import PairSampler  # noqa: E402
from usvdash.models import PACKAGED_DIR  # noqa: E402

ORIGINAL = (PACKAGED_DIR / "nanotrack_v2_backbone.onnx", PACKAGED_DIR / "nanotrack_v2_head.onnx")


@pytest.fixture(autouse=True)
def one_thread() -> Iterator[None]:
    """One thread: on a shared 2-core machine more threads only thrash."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_labels_follow_the_ellipses_and_ltrb_the_decode() -> None:
    box = torch.tensor([[127.0 + 32.0, 127.0, 96.0, 64.0]])  # cx, cy (crop px), w, h: 2 cells right
    labels, ltrb = (t[0].numpy() for t in targets(box))
    px, py = grid_points().numpy()
    assert labels[(py == 0) & (px == 32)].tolist() == [1]
    assert (labels[np.abs(px - 32) > 48] == 0).all()  # outside the w/2 ellipse
    assert labels[(py == 0) & (px == 32 + 32)].tolist() == [-1]  # between the ellipses: ignored
    # The tracker decodes x1 = px - l, x2 = px + r: the target's own box at every point.
    assert np.allclose(px - ltrb[0], 32 - 48) and np.allclose(px + ltrb[2], 32 + 48)
    assert np.allclose(py - ltrb[1], -32) and np.allclose(py + ltrb[3], 32)
    tiny = targets(torch.tensor([[127.0 + 5.0, 127.0 - 3.0, 6.0, 6.0]]))[0][0]
    assert int((tiny == 1).sum()) == 1 and int(tiny[8, 8]) == 1  # no point inside: the nearest one


def test_param_errors_name_the_field() -> None:
    with pytest.raises(ConfigError, match="freeze_blocks must be in 0..9, got 12"):
        train_params({"freeze_blocks": 12})
    with pytest.raises(ConfigError, match="nanotrack --param lr_head unknown; choose from: .*freeze_blocks"):
        train_params({"lr_head": 1.0})


def _batch(sampler: PairSampler, n: int) -> dict[str, Any]:
    pairs = [sampler.pair(0, k) for k in range(n)]
    return {"z": torch.from_numpy(np.stack([p.z.transpose(2, 0, 1) for p in pairs]).astype(np.float32)),
            "x": torch.from_numpy(np.stack([p.x.transpose(2, 0, 1) for p in pairs]).astype(np.float32)),
            "box_x": torch.from_numpy(np.stack([p.box_x for p in pairs]).astype(np.float32))}


def test_loss_falls_on_a_fixed_batch(rendered_sequences: Path) -> None:
    torch.manual_seed(0)
    model_kind = trainable()
    seqs = list(load_dataset(rendered_sequences, "got10k").sequences[2:])  # the large and the turning boat
    batch = _batch(PairSampler(seqs, model_kind.pair_config({}), seed=3), 4)
    model = model_kind.build({})
    opt = model_kind.optimizer(model, 1e-4, 0.0)
    losses = []
    for _ in range(6):
        loss = model_kind.loss(model, batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.8 * losses[0], losses


def test_usvdash_train_nanotrack_on_a_tiny_set(rendered_sequences: Path, tmp_path: Path) -> None:
    from usvdash.learn.train import TrainConfig, train

    train_on, val_on = "usvsim_0004_fast_manoeuvre", "usvsim_0002_moderate"
    cfg = TrainConfig(model="nanotrack", data=(str(rendered_sequences / train_on),),
                      val=(str(rendered_sequences / val_on),), out=tmp_path, epochs=1, pairs_per_epoch=6,
                      batch_size=3, lr=1e-4, lr_final=1e-4, threads=1, val_max_frames=5)
    history = train(cfg, progress=False)
    assert len(history["step_loss"]) == 2 and all(np.isfinite(history["step_loss"]))
    files = [tmp_path / "export" / f for f in SEA_FILES]
    card = json.loads((tmp_path / "export" / "nanotrack_sea_backbone.json").read_text())
    assert card["trained_on"][0]["sequences"] == [train_on]
    assert card["validated_on"][0]["sequences"] == [val_on]
    new, old = from_onnx(*files).state_dict(), from_onnx(*ORIGINAL).state_dict()
    frozen, trained = "backbone.features.3.conv.3.weight", "backbone.features.4.conv.3.weight"
    assert torch.equal(new[frozen], old[frozen]) and not torch.equal(new[trained], old[trained])
    assert not torch.equal(new["head.cls_pred.0.weight"], old["head.cls_pred.0.weight"])
