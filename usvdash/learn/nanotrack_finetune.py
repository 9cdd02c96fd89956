"""``usvdash train nanotrack``: NanoTrack v2 fine-tuned from the published weights, with its own loss.

Labels on the 16 x 16 score grid (points ``p = stride (i - 8)`` crop pixels from the search-crop
centre, the tracker's own decode), after SiamBAN / NanoTrack's ellipse assignment, for a target
``(cx, cy, w, h)`` in the search crop:

- positive where ``((px - cx) / (w/4))^2 + ((py - cy) / (h/4))^2 < 1`` (the nearest point when
  no point falls inside: small targets keep one positive),
- negative where ``((px - cx) / (w/2))^2 + ((py - cy) / (h/2))^2 > 1``, ignored in between.

Loss ``L = w_cls L_cls + w_loc L_loc``: ``L_cls = (NLL_pos + NLL_neg) / 2`` on the 2-way log-softmax
(pysot's ``select_cross_entropy_loss``); ``L_loc`` is the IoU loss ``-log((I + 1) / (U + 1))`` of the
predicted distances ``(l, t, r, b)`` against ``(px - x1, py - y1, x2 - px, y2 - py)`` at the positive
points (SiamBAN's ``IOULoss``). The first ``freeze_blocks`` backbone blocks keep the published
weights; the rest trains with AdamW at a low learning rate (``--lr 3e-5``).

The export writes the weights into copies of the published graphs (``nanotrack_torch.export_onnx``):
``nanotrack_sea_backbone.onnx`` and ``nanotrack_sea_head.onnx``, which tracker ``nanotrack`` runs
with ``model: nanotrack-sea``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F  # noqa: N812

from usvdash.errors import ConfigError
from usvdash.learn.nanotrack_torch import SCORE_SIZE, SEARCH_PX, STRIDE_PX, NanoTrackV2, export_onnx, from_onnx
from usvdash.learn.pairs import PairConfig

SEA_FILES = ("nanotrack_sea_backbone.onnx", "nanotrack_sea_head.onnx")
"""The exported pair's file names (the model registry's names for ``model: nanotrack-sea``)."""
_V2_FILES = ("nanotrack_v2_backbone.onnx", "nanotrack_v2_head.onnx")


@dataclass(frozen=True)
class NanoTrackTrainParams:
    """``--param`` settings of ``usvdash train nanotrack``."""

    freeze_blocks: int = 4
    """Backbone blocks ``features.0`` .. ``features.{n-1}`` stay frozen (0: train everything)."""
    cls_weight: float = 1.0
    loc_weight: float = 1.0
    shift_px: float = 48.0
    """Search-crop centre jitter (crop pixels): NanoTrack searches a 255 crop, so wider than SiamFC's."""
    scale_jitter: float = 0.15
    stretch: float = 0.05
    """Per-axis aspect jitter of both crops, ``exp(U(-s, s))``: keeps the box regression from taking on
    the training boxes' aspect ratios (the synthetic boats are wide; UAV views of boats are not)."""
    max_gap_frames: int = 100

    def __post_init__(self) -> None:
        if not 0 <= self.freeze_blocks <= 9:
            raise ConfigError(f"freeze_blocks must be in 0..9, got {self.freeze_blocks}")
        if self.cls_weight < 0 or self.loc_weight < 0:
            raise ConfigError(f"cls_weight and loc_weight must be >= 0, got {self.cls_weight}, {self.loc_weight}")


def train_params(params: Mapping[str, Any]) -> NanoTrackTrainParams:
    known = {f.name for f in fields(NanoTrackTrainParams)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ConfigError(f"nanotrack --param {', '.join(unknown)} unknown; choose from: {', '.join(sorted(known))}")
    return NanoTrackTrainParams(**params)


def grid_points() -> torch.Tensor:
    """``2 x S x S`` point coordinates (crop pixels from the search-crop centre), as the tracker decodes."""
    offsets = STRIDE_PX * (torch.arange(SCORE_SIZE, dtype=torch.float32) - SCORE_SIZE // 2)
    py, px = torch.meshgrid(offsets, offsets, indexing="ij")
    return torch.stack([px, py])


def targets(box_x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(labels ``B x S x S``: 1 positive, 0 negative, -1 ignored; ltrb targets ``B x 4 x S x S``).

    ``box_x`` is ``B x 4`` ``(cx, cy, w, h)`` in search-crop pixels (origin top-left, as ``Pair.box_x``).
    """
    px, py = grid_points().to(box_x)[:, None]  # 1 x S x S each
    half = (SEARCH_PX - 1) / 2.0
    cx, cy = box_x[:, 0, None, None] - half, box_x[:, 1, None, None] - half
    w, h = box_x[:, 2, None, None], box_x[:, 3, None, None]
    ltrb = torch.stack([px - (cx - w / 2), py - (cy - h / 2), (cx + w / 2) - px, (cy + h / 2) - py], dim=1)
    inner = ((px - cx) / (w / 4)) ** 2 + ((py - cy) / (h / 4)) ** 2
    outer = ((px - cx) / (w / 2)) ** 2 + ((py - cy) / (h / 2)) ** 2
    labels = torch.full(inner.shape, -1, dtype=torch.long, device=box_x.device)
    labels[outer > 1] = 0
    pos = inner < 1
    nearest = F.one_hot(inner.flatten(1).argmin(1), inner[0].numel()).reshape(inner.shape).bool()
    pos |= nearest & ~pos.flatten(1).any(1)[:, None, None]
    labels[pos] = 1
    return labels, ltrb


def loss_terms(cls: torch.Tensor, loc: torch.Tensor, box_x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(classification loss, IoU loss) for head outputs ``cls B x 2 x S x S`` and ``loc B x 4 x S x S``."""
    labels, ltrb = targets(box_x)
    nll = -F.log_softmax(cls, dim=1).gather(1, labels.clamp(min=0)[:, None]).squeeze(1)
    pos, neg = labels == 1, labels == 0
    cls_loss = 0.5 * nll[pos].mean() + 0.5 * nll[neg].mean()
    p = loc.permute(0, 2, 3, 1)[pos]  # P x 4
    t = ltrb.permute(0, 2, 3, 1)[pos]
    area_p = (p[:, 0] + p[:, 2]) * (p[:, 1] + p[:, 3])
    area_t = (t[:, 0] + t[:, 2]) * (t[:, 1] + t[:, 3])
    w_i = (torch.minimum(p[:, 0], t[:, 0]) + torch.minimum(p[:, 2], t[:, 2])).clamp(min=0)
    h_i = (torch.minimum(p[:, 1], t[:, 1]) + torch.minimum(p[:, 3], t[:, 3])).clamp(min=0)
    inter = w_i * h_i
    return cls_loss, (-torch.log((inter + 1.0) / (area_p + area_t - inter + 1.0))).mean()


def freeze(model: NanoTrackV2, blocks: int) -> None:
    """The first ``blocks`` backbone blocks stop training; the rest, and the head, train."""
    for i, block in enumerate(model.backbone.features):
        for param in block.parameters():
            param.requires_grad_(i >= blocks)


class _TorchNets:
    """NanoTrack3's network interface (``set_template``, ``search``) on the in-memory torch model."""

    def __init__(self, model: NanoTrackV2) -> None:
        self.model = model
        self.template: torch.Tensor | None = None

    def _run(self, blob: np.ndarray) -> torch.Tensor:
        device = next(self.model.parameters()).device
        return self.model.backbone(torch.from_numpy(np.ascontiguousarray(blob)).to(device))

    def set_template(self, z_crop: np.ndarray) -> None:
        with torch.no_grad():
            self.template = self._run(z_crop)

    def search(self, x_crop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert self.template is not None, "set_template() comes first"
        with torch.no_grad():
            cls, loc = self.model.head(self.template, self._run(x_crop))
        return cls[0].cpu().numpy(), loc[0].cpu().numpy()


class NanoTrackTrainable:
    """``usvdash train nanotrack``: fine-tunes the published NanoTrack v2 (see the module docstring)."""

    name = "nanotrack"
    tracker = "nanotrack-sea"

    def __init__(self) -> None:
        self._weights = (1.0, 1.0)

    def pair_config(self, params: Mapping[str, Any]) -> PairConfig:
        p = train_params(params)
        return PairConfig(shift_px=p.shift_px, scale_jitter=p.scale_jitter, stretch=p.stretch,
                          max_gap_frames=p.max_gap_frames)

    def build(self, params: Mapping[str, Any]) -> NanoTrackV2:
        from usvdash.pipeline.trackers.models import model_path

        p = train_params(params)
        model = from_onnx(*(model_path(f) for f in _V2_FILES))
        freeze(model, p.freeze_blocks)
        self._weights = (p.cls_weight, p.loc_weight)
        return model

    def optimizer(self, model: Any, lr: float, weight_decay: float) -> torch.optim.Optimizer:
        """AdamW on the unfrozen parameters: one step size for layers whose gradients differ 1000-fold."""
        return torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=lr,
                                 weight_decay=weight_decay)

    def loss(self, model: Any, batch: Mapping[str, Any]) -> torch.Tensor:
        cls, loc = model(batch["z"], batch["x"])
        cls_loss, loc_loss = loss_terms(cls, loc, batch["box_x"])
        return self._weights[0] * cls_loss + self._weights[1] * loc_loss

    def export(self, model: Any, out_dir: Path) -> list[Path]:
        from usvdash.pipeline.trackers.models import model_path

        outs = (out_dir / SEA_FILES[0], out_dir / SEA_FILES[1])
        export_onnx(model.cpu(), (model_path(_V2_FILES[0]), model_path(_V2_FILES[1])), outs)
        return list(outs)

    def tracker_factory(self, model: Any) -> Callable[[], Any]:
        from usvdash.pipeline.trackers.nanotrack3 import NanoTrack3, NanoTrack3Params

        def make() -> Any:
            tracker = NanoTrack3(NanoTrack3Params(score_size=16, engine="opencv"), files=_V2_FILES)
            tracker._nets = _TorchNets(model)  # type: ignore[assignment]  # same pipeline, torch nets
            return tracker

        return make


def trainable() -> NanoTrackTrainable:
    """The ``nanotrack`` entry of ``usvdash train``: NanoTrack v2 fine-tuned from the published weights."""
    return NanoTrackTrainable()
