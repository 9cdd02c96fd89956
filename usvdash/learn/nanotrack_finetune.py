"""Fine-tuning NanoTrack v2 on maritime pairs with the loss NanoTrack trains with.

Labels on the 16 x 16 score grid (points ``p = stride (i - 8)`` crop pixels from the search-crop
centre, the tracker's own decode), after SiamBAN / NanoTrack's ellipse assignment, for a target
``(cx, cy, w, h)`` in the search crop:

- positive where ``((px - cx) / (w/4))^2 + ((py - cy) / (h/4))^2 < 1`` (the nearest point when
  no point falls inside: small targets keep one positive),
- negative where ``((px - cx) / (w/2))^2 + ((py - cy) / (h/2))^2 > 1``, ignored in between;
  negative pairs (template of another sequence) have every point negative.

Loss ``L = w_cls L_cls + w_loc L_loc``: ``L_cls = (NLL_pos + NLL_neg) / 2`` on the 2-way log-softmax
(pysot's ``select_cross_entropy_loss``); ``L_loc`` is the IoU loss ``-log((I + 1) / (U + 1))`` of the
predicted distances ``(l, t, r, b)`` against ``(px - x1, py - y1, x2 - px, y2 - py)`` at the positive
points (SiamBAN's ``IOULoss``). AdamW with a low learning rate; the backbone's first
``freeze_blocks`` blocks keep the published weights.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch.nn import functional as F  # noqa: N812

from usvdash.learn.nanotrack_torch import SCORE_SIZE, SEARCH_PX, STRIDE_PX, NanoTrackV2
from usvdash.learn.pairs import Pair, PairConfig, PairSampler


@dataclass(frozen=True)
class FinetuneConfig:
    """How a NanoTrack v2 is fine-tuned (pairs, optimiser, loss weights, frozen layers)."""

    pairs: int = 2048
    """Training pairs drawn in all (a few thousand at most on a CPU)."""
    batch: int = 16
    lr: float = 3e-5
    weight_decay: float = 1e-4
    freeze_blocks: int = 4
    """Backbone blocks ``features.0`` .. ``features.{n-1}`` stay frozen (0: train everything)."""
    neg_fraction: float = 0.1
    """Share of pairs whose template is swapped for another sequence's (all points negative)."""
    cls_weight: float = 1.0
    loc_weight: float = 1.0
    seed: int = 0
    threads: int = 1
    pair: PairConfig = PairConfig(shift_px=48.0)
    """The pair sampler's geometry and augmentation (``usvdash.learn.pairs``)."""

    def __post_init__(self) -> None:
        if isinstance(self.pair, dict):
            object.__setattr__(self, "pair", PairConfig(**self.pair))
        if self.pairs < 1 or self.batch < 1 or self.threads < 1:
            raise ValueError(f"pairs, batch and threads must be >= 1, got {self.pairs}, {self.batch}, {self.threads}")
        if not 0.0 < self.lr <= 1e-2:
            raise ValueError(f"lr must be in (0, 0.01], got {self.lr}")
        if not 0 <= self.freeze_blocks <= 9:
            raise ValueError(f"freeze_blocks must be in 0..9, got {self.freeze_blocks}")
        if not 0.0 <= self.neg_fraction < 1.0:
            raise ValueError(f"neg_fraction must be in [0, 1), got {self.neg_fraction}")

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def grid_points() -> np.ndarray:
    """``2 x S x S`` point coordinates (crop pixels from the search-crop centre), as the tracker decodes."""
    offsets = STRIDE_PX * (np.arange(SCORE_SIZE) - SCORE_SIZE // 2)
    px, py = np.meshgrid(offsets, offsets)
    return np.stack([px, py]).astype(np.float32)


def targets(box_x: np.ndarray, negative: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(labels ``S x S``: 1 positive, 0 negative, -1 ignored; ltrb targets ``4 x S x S``) for one pair.

    ``box_x`` is ``(cx, cy, w, h)`` in search-crop pixels (crop origin top-left, as ``Pair.box_x``).
    """
    points = grid_points()
    half = (SEARCH_PX - 1) / 2.0
    cx, cy, w, h = float(box_x[0]) - half, float(box_x[1]) - half, float(box_x[2]), float(box_x[3])
    px, py = points
    ltrb = np.stack([px - (cx - w / 2), py - (cy - h / 2), (cx + w / 2) - px, (cy + h / 2) - py])
    labels = np.full((SCORE_SIZE, SCORE_SIZE), -1, dtype=np.int64)
    if negative:
        labels[:] = 0
        return labels, ltrb.astype(np.float32)
    inner = np.square((px - cx) / (w / 4)) + np.square((py - cy) / (h / 4))
    outer = np.square((px - cx) / (w / 2)) + np.square((py - cy) / (h / 2))
    labels[outer > 1] = 0
    pos = inner < 1
    if not pos.any():
        pos = np.zeros_like(pos)
        pos[np.unravel_index(int(np.argmin(inner)), pos.shape)] = True
    labels[pos] = 1
    return labels, ltrb.astype(np.float32)


@dataclass(frozen=True)
class Batch:
    """Tensors of one step: crops ``B x 3 x N x N`` (BGR 0..255), labels ``B x S x S``, ltrb ``B x 4 x S x S``."""

    z: torch.Tensor
    x: torch.Tensor
    labels: torch.Tensor
    ltrb: torch.Tensor


def make_batch(pairs: Sequence[Pair], rng: np.random.Generator, neg_fraction: float) -> Batch:
    """Stack pairs; with probability ``neg_fraction`` a pair takes a template of another sequence."""
    zs, xs, labels, ltrbs = [], [], [], []
    for pair in pairs:
        z = pair.z
        others = [p for p in pairs if p.sequence != pair.sequence]
        negative = bool(others) and rng.random() < neg_fraction
        if negative:
            z = others[int(rng.integers(len(others)))].z
        lab, ltrb = targets(pair.box_x, negative)
        zs.append(z)
        xs.append(pair.x)
        labels.append(lab)
        ltrbs.append(ltrb)

    def crops(items: list[np.ndarray]) -> torch.Tensor:
        return torch.from_numpy(np.stack(items).transpose(0, 3, 1, 2).astype(np.float32))

    return Batch(crops(zs), crops(xs), torch.from_numpy(np.stack(labels)), torch.from_numpy(np.stack(ltrbs)))


def loss_terms(cls: torch.Tensor, loc: torch.Tensor, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
    """(classification loss, IoU loss) for head outputs ``cls B x 2 x S x S`` and ``loc B x 4 x S x S``."""
    logp = F.log_softmax(cls, dim=1)
    labels = batch.labels
    nll = -logp.gather(1, labels.clamp(min=0)[:, None]).squeeze(1)
    pos, neg = labels == 1, labels == 0
    cls_loss = 0.5 * (nll[pos].mean() if pos.any() else nll.sum() * 0) + 0.5 * nll[neg].mean()
    if not pos.any():
        return cls_loss, loc.sum() * 0
    p = loc.permute(0, 2, 3, 1)[pos]  # P x 4
    t = batch.ltrb.permute(0, 2, 3, 1)[pos]
    area_p = (p[:, 0] + p[:, 2]) * (p[:, 1] + p[:, 3])
    area_t = (t[:, 0] + t[:, 2]) * (t[:, 1] + t[:, 3])
    w_i = torch.minimum(p[:, 0], t[:, 0]) + torch.minimum(p[:, 2], t[:, 2])
    h_i = torch.minimum(p[:, 1], t[:, 1]) + torch.minimum(p[:, 3], t[:, 3])
    inter = w_i.clamp(min=0) * h_i.clamp(min=0)
    union = area_p + area_t - inter
    return cls_loss, (-torch.log((inter + 1.0) / (union + 1.0))).mean()


def trainable(model: NanoTrackV2, freeze_blocks: int) -> list[torch.nn.Parameter]:
    """Freeze the first ``freeze_blocks`` backbone blocks; the rest (and the head) train."""
    params = []
    for i, block in enumerate(model.backbone.features):
        for param in block.parameters():
            param.requires_grad_(i >= freeze_blocks)
            if i >= freeze_blocks:
                params.append(param)
    params += list(model.head.parameters())
    return params


@dataclass(frozen=True)
class StepLog:
    """One optimiser step: the loss terms and the pairs seen so far."""

    step: int
    pairs: int
    loss: float
    cls_loss: float
    loc_loss: float
    wall_s: float


def finetune(model: NanoTrackV2, sampler: PairSampler, cfg: FinetuneConfig,
             on_step: Callable[[StepLog], None] | None = None) -> list[StepLog]:
    """Fine-tune ``model`` in place on ``cfg.pairs`` pairs from ``sampler``; returns the step log."""
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng([cfg.seed, 1])
    opt = torch.optim.AdamW(trainable(model, cfg.freeze_blocks), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps = math.ceil(cfg.pairs / cfg.batch)
    model.train()
    log: list[StepLog] = []
    start = time.perf_counter()
    for step in range(steps):
        n = min(cfg.batch, cfg.pairs - step * cfg.batch)
        batch = make_batch([sampler.pair(0, step * cfg.batch + k) for k in range(n)], rng, cfg.neg_fraction)
        cls, loc = model(batch.z, batch.x)
        cls_loss, loc_loss = loss_terms(cls, loc, batch)
        loss = cfg.cls_weight * cls_loss + cfg.loc_weight * loc_loss
        opt.zero_grad()
        loss.backward()
        opt.step()
        entry = StepLog(step, step * cfg.batch + n, loss.item(), cls_loss.item(), loc_loss.item(),
                        time.perf_counter() - start)
        log.append(entry)
        if on_step:
            on_step(entry)
    model.eval()
    return log
