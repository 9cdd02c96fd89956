"""The training loop of ``usvdash train``: split, pairs, optimiser, checkpoints, curves, validation.

Output folder::

    split.json               which sequences trained and which validated (held out), from which source
    checkpoints/last.pt      model + optimiser + history after the last finished epoch (``--resume``)
    checkpoints/epoch_NNN.pt the same per epoch
    history.json             per epoch: mean loss, validation AUC, wall time; per step: loss
    loss.png, val_auc.png    the curves
    export/                  the runtime model file(s) and ``<model>.json``, the model card

Validation runs the model's own runtime tracker (on the in-memory model) over the held-out
sequences and scores it with the benchmark's metrics (``usvdash.bench.metrics``, pytracking's
rules), so the curve is the number ``usvdash bench`` would print on the same frames.
On the CPU a run is deterministic for a seed: every pair has its own random stream
(``PairSampler.pair(epoch, index)``), ``torch.manual_seed`` and deterministic algorithms.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence as Seq
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from usvdash.bench.datasets import Sequence
from usvdash.errors import ConfigError
from usvdash.learn.pairs import PairSampler
from usvdash.learn.registry import TRAINABLE, Trainable
from usvdash.learn.sources import SourceSpec, materialise, parse_spec, source_label


@dataclass(frozen=True)
class TrainConfig:
    """Everything a run depends on (written into split.json and the checkpoints)."""

    model: str
    data: tuple[str, ...]
    out: Path
    val: tuple[str, ...] = ()
    epochs: int = 5
    pairs_per_epoch: int = 1000
    batch_size: int = 8
    lr: float = 1e-2
    lr_final: float = 1e-4
    weight_decay: float = 5e-4
    seed: int = 0
    device: str = "cpu"
    workers: int = 0
    threads: int = 2
    val_fraction: float = 0.2
    val_max_frames: int = 0
    """Validation scores the first N frames of each held-out sequence (0: all frames)."""
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        checks = {"--epochs": self.epochs >= 1, "--pairs-per-epoch": self.pairs_per_epoch >= 1,
                  "--batch-size": self.batch_size >= 1, "--lr": self.lr > 0, "--workers": self.workers >= 0,
                  "--threads": self.threads >= 1, "--val-max-frames": self.val_max_frames >= 0}
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(f"{name} out of range (epochs, pairs, batch size, threads >= 1; lr > 0; "
                                  f"workers, val frames >= 0)")
        if self.device not in ("cpu", "cuda"):
            raise ConfigError(f"--device must be cpu or cuda, got {self.device!r}")
        if not self.data:
            raise ConfigError("--data SPEC is needed (at least one)")
        if not 0.0 < self.val_fraction < 1.0:
            raise ConfigError(f"--val-fraction must be in (0, 1), got {self.val_fraction}")


def _key(seq: Sequence) -> str:
    """A sequence's identity across sources: its first frame's file."""
    return str(seq.frames[0].resolve())


def split(cfg: TrainConfig) -> tuple[list[Sequence], list[Sequence], dict[str, Any]]:
    """Training and validation sequences, and their description for split.json.

    With ``--val``: those sequences validate, and any of them also named by ``--data`` is left out
    of training. Without: a seeded ``val_fraction`` of the ``--data`` sequences is held out.
    """
    cache = cfg.out / "data"
    train_src: list[tuple[SourceSpec, list[Sequence]]] = [
        (spec, materialise(spec, cache)) for spec in (parse_spec(t) for t in cfg.data)]
    val_src = [(spec, materialise(spec, cache)) for spec in (parse_spec(t, option="--val") for t in cfg.val)]
    if val_src:
        held = {_key(s) for _, seqs in val_src for s in seqs}
    else:
        every = [s for _, seqs in train_src for s in seqs]
        if len(every) < 2:
            raise ConfigError("--data has one sequence: give --val SPEC, or more sequences to hold some out")
        order = np.random.default_rng(cfg.seed).permutation(len(every))
        n_val = max(1, int(round(cfg.val_fraction * len(every))))
        held = {_key(every[int(i)]) for i in order[:n_val]}
        val_src = [(spec, [s for s in seqs if _key(s) in held]) for spec, seqs in train_src]
    train_src = [(spec, [s for s in seqs if _key(s) not in held]) for spec, seqs in train_src]
    train = [s for _, seqs in train_src for s in seqs]
    val = [s for _, seqs in val_src for s in seqs]
    if not train or not val:
        raise ConfigError(f"the split left {len(train)} training and {len(val)} validation sequences; "
                          f"both must be > 0")
    doc = {
        "model": cfg.model, "seed": cfg.seed,
        "train": [{"source": source_label(spec), "sequences": [s.name for s in seqs]}
                  for spec, seqs in train_src if seqs],
        "val": [{"source": source_label(spec), "sequences": [s.name for s in seqs]}
                for spec, seqs in val_src if seqs],
    }
    return train, val, doc


class _Pairs(torch.utils.data.Dataset):
    """Pairs of one epoch as a torch Dataset (any worker draws the same pair for an index)."""

    def __init__(self, sampler: PairSampler, epoch: int, count: int) -> None:
        self.sampler, self.epoch, self.count = sampler, epoch, count

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, index: int) -> dict[str, np.ndarray]:
        p = self.sampler.pair(self.epoch, index)
        return {"z": p.z.transpose(2, 0, 1).astype(np.float32), "x": p.x.transpose(2, 0, 1).astype(np.float32),
                "box_z": p.box_z.astype(np.float32), "box_x": p.box_x.astype(np.float32)}


def validate(trainable: Trainable, model: Any, val: Seq[Sequence], max_frames: int) -> tuple[float, dict[str, float]]:
    """Mean AUC (percent) of the runtime tracker on ``val`` and per-sequence AUC."""
    from usvdash.bench.metrics import score_sequences
    from usvdash.bench.runner import track_sequence

    model.eval()
    make = trainable.tracker_factory(model)
    names, preds, gts, vis = [], [], [], []
    for seq in val:
        if max_frames:
            n = min(len(seq), max_frames)
            seq = Sequence(seq.name, seq.frames[:n], seq.gt[:n], None if seq.visible is None else seq.visible[:n],
                           seq.tags, seq.layout, seq.resolution)
        outcome = track_sequence(trainable.name, seq, lambda _name: make())
        if outcome.boxes is None:
            raise RuntimeError(f"validation on {seq.name} failed:\n{outcome.error}")
        names.append(seq.name)
        preds.append(outcome.boxes)
        gts.append(seq.gt)
        vis.append(seq.visible)
    curves = score_sequences(names, preds, gts, vis)
    per_seq = {n: float(curves.success[i].mean() * 100.0) for i, n in enumerate(names)}
    return float(curves.success.mean(axis=0).mean() * 100.0), per_seq


def _plot(history: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.asarray(history["step_loss"], dtype=np.float64)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if len(steps):
        ax.plot(np.arange(1, len(steps) + 1), steps, lw=0.5, alpha=0.4, label="per step")
        k = max(1, len(steps) // 50)
        smooth = np.convolve(steps, np.ones(k) / k, mode="valid")
        ax.plot(np.arange(k, len(steps) + 1), smooth, lw=1.5, label=f"mean of {k}")
    ax.set_xlabel("step")
    ax.set_ylabel("balanced logistic loss")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "loss.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    epochs = [e["epoch"] for e in history["epochs"]]
    ax.plot(epochs, [e["val_auc"] for e in history["epochs"]], "o-")
    ax.set_xlabel("epoch")
    ax.set_ylabel("validation AUC (%)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "val_auc.png", dpi=110)
    plt.close(fig)


def _lr_at(cfg: TrainConfig, step: int, total: int) -> float:
    """Log-linear decay from ``lr`` to ``lr_final`` over the run (SiamFC's schedule, per step)."""
    frac = step / max(total - 1, 1)
    return cfg.lr * math.exp(frac * math.log(cfg.lr_final / cfg.lr))


def train(cfg: TrainConfig, *, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Run (or continue) a training; returns the history."""
    from tqdm import tqdm

    trainable: Trainable = TRAINABLE.make(cfg.model)
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda: no CUDA device is visible to torch; use --device cpu")
    device = torch.device(cfg.device)
    torch.manual_seed(cfg.seed)
    if cfg.device == "cpu":
        torch.set_num_threads(cfg.threads)
        torch.use_deterministic_algorithms(True)
    cfg.out.mkdir(parents=True, exist_ok=True)
    train_seqs, val_seqs, split_doc = split(cfg)
    (cfg.out / "split.json").write_text(json.dumps(split_doc, indent=2) + "\n")
    sampler = PairSampler(train_seqs, trainable.pair_config(cfg.params), cfg.seed)
    model = trainable.build(cfg.params).to(device)
    if cfg.device == "cpu":
        model = model.to(memory_format=torch.channels_last)
    make_opt = getattr(trainable, "optimizer", None)  # a fine-tuned model may bring its own (AdamW)
    opt = (make_opt(model, cfg.lr, cfg.weight_decay) if make_opt else
           torch.optim.SGD(model.parameters(), lr=cfg.lr, momentum=0.9, weight_decay=cfg.weight_decay))
    history: dict[str, Any] = {"config": _config_doc(cfg), "epochs": [], "step_loss": []}
    start_epoch = 0
    ckpt_dir = cfg.out / "checkpoints"
    last = ckpt_dir / "last.pt"
    if resume:
        if not last.is_file():
            raise ConfigError(f"--resume: no checkpoint at {last}")
        state = torch.load(last, map_location=device, weights_only=False)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        history = state["history"]
        start_epoch = int(state["epoch"]) + 1
        torch.set_rng_state(state["torch_rng"])
    steps_per_epoch = math.ceil(cfg.pairs_per_epoch / cfg.batch_size)
    total = steps_per_epoch * cfg.epochs
    t_run = time.perf_counter()
    for epoch in range(start_epoch, cfg.epochs):
        model.train()
        loader = torch.utils.data.DataLoader(_Pairs(sampler, epoch, cfg.pairs_per_epoch), batch_size=cfg.batch_size,
                                             shuffle=False, num_workers=cfg.workers)
        losses: list[float] = []
        bar = tqdm(loader, desc=f"{cfg.model} epoch {epoch + 1}/{cfg.epochs}", unit="batch", disable=not progress)
        for i, batch in enumerate(bar):
            step = epoch * steps_per_epoch + i
            for group in opt.param_groups:
                group["lr"] = _lr_at(cfg, step, total)
            tensors = {k: v.to(device) for k, v in batch.items()}
            if cfg.device == "cpu":
                tensors["z"] = tensors["z"].contiguous(memory_format=torch.channels_last)
                tensors["x"] = tensors["x"].contiguous(memory_format=torch.channels_last)
            loss = trainable.loss(model, tensors)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.4f}")
        bar.close()
        auc, per_seq = validate(trainable, model, val_seqs, cfg.val_max_frames)
        history["step_loss"].extend(losses)
        history["epochs"].append({"epoch": epoch + 1, "loss": float(np.mean(losses)), "val_auc": auc,
                                  "val_auc_per_sequence": per_seq, "wall_s": time.perf_counter() - t_run})
        print(f"{cfg.model} epoch {epoch + 1}: loss {np.mean(losses):.4f}, validation AUC {auc:.1f}", flush=True)
        ckpt_dir.mkdir(exist_ok=True)
        state = {"model": model.state_dict(), "optimizer": opt.state_dict(), "epoch": epoch, "history": history,
                 "torch_rng": torch.get_rng_state(), "config": _config_doc(cfg)}
        torch.save(state, ckpt_dir / f"epoch_{epoch + 1:03d}.pt")
        torch.save(state, last)
        (cfg.out / "history.json").write_text(json.dumps(history, indent=2) + "\n")
        _plot(history, cfg.out)
    model.eval()
    paths = trainable.export(model.to(memory_format=torch.contiguous_format), cfg.out / "export")
    _write_card(cfg, paths, split_doc, history)
    return history


def _config_doc(cfg: TrainConfig) -> dict[str, Any]:
    doc = asdict(cfg)
    doc["out"] = cfg.out.name
    doc["data"], doc["val"] = list(cfg.data), list(cfg.val)
    return doc


def _write_card(cfg: TrainConfig, paths: list[Path], split_doc: dict[str, Any], history: dict[str, Any]) -> None:
    """``export/<first file>.json``: what the model was trained and validated on, and how well."""
    from usvdash.pipeline.trackers.models import sha256_of

    last = history["epochs"][-1] if history["epochs"] else {}
    card = {
        "model": cfg.model,
        "files": {p.name: sha256_of(p) for p in paths},
        "trained_on": split_doc["train"],
        "validated_on": split_doc["val"],
        "config": {k: v for k, v in _config_doc(cfg).items() if k not in ("out",)},
        "val_auc": last.get("val_auc"),
        "val_auc_per_sequence": last.get("val_auc_per_sequence"),
        "val_max_frames": cfg.val_max_frames,
        "epochs_trained": len(history["epochs"]),
        "wall_s": last.get("wall_s"),
    }
    paths[0].with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
