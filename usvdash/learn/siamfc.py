"""SiamFC in torch (Bertinetto et al. 2016), the BN variant, with a width multiplier for CPU training.

Embedding (AlexNet-style, as published; conv2/4/5 in two groups; BN after every conv but the last):
conv 11x11/2 (96) - pool 3/2 - conv 5x5 (256) - pool 3/2 - conv 3x3 (384) - conv 3x3 (384) -
conv 3x3 (256); channels times ``width``. Total stride 8: 127 -> 6 x 6, 255 -> 22 x 22, response
17 x 17 = ``0.001 (phi(z) * phi(x)) + b`` (the published output adjust: a fixed 0.001 scale, a
learnt bias).

Loss: logistic on the 17 x 17 map with the published labels: +1 where the cell lies within
``R = 16`` crop pixels of the target centre (cell ``j`` sits at ``(instance - 1) / 2 + 8 (j - 8)``),
-1 elsewhere; positives and negatives each weigh half (the balanced loss of the paper's code).
The target centre comes from the pair sampler, so shift jitter moves the positives with it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from usvdash.errors import ConfigError
from usvdash.learn.pairs import PairConfig

TOTAL_STRIDE = 8
OUT_SCALE = 0.001


@dataclass(frozen=True)
class SiamFcModelParams:
    """Settings of ``usvdash train siamfc`` beyond the shared ones (``--param key=value``)."""

    width: float = 0.5
    """Channel multiplier of the AlexNet embedding (1.0: the published 96-256-384-384-256)."""
    radius_px: float = 16.0
    """Label radius in search-crop pixels (published: 16, i.e. 2 cells at stride 8)."""
    shift_px: float = 24.0
    scale_jitter: float = 0.15
    max_gap_frames: int = 100
    instance_px: int = 255
    """Search crop side in training (the tracker always uses 255). The net is fully convolutional:
    191 gives a 9 x 9 map (targets up to 32 px off-centre) at ~0.56 of the cost, for CPU runs."""

    def __post_init__(self) -> None:
        if not 0.05 <= self.width <= 4.0:
            raise ConfigError(f"--param width must be in 0.05..4, got {self.width}")
        if self.radius_px <= 0:
            raise ConfigError(f"--param radius_px must be > 0, got {self.radius_px}")
        if self.instance_px < 127 + 2 * TOTAL_STRIDE or (self.instance_px - 127) % TOTAL_STRIDE:
            raise ConfigError(f"--param instance_px must be 127 + 8 k (k >= 2), got {self.instance_px}")


def model_params(params: Mapping[str, Any]) -> SiamFcModelParams:
    allowed = {f.name: f.type for f in fields(SiamFcModelParams)}
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ConfigError(f"siamfc has no --param {', '.join(unknown)}; choose from: {', '.join(allowed)}")
    defaults = SiamFcModelParams()
    values = {k: type(getattr(defaults, k))(v) for k, v in params.items()}
    return SiamFcModelParams(**values)


def _channels(n: int, width: float) -> int:
    return max(4, int(round(n * width / 4.0)) * 4)  # divisible by the two groups (and by 4)


class SiamFcNet(nn.Module):
    """The embedding plus the correlation head; ``forward(z, x)`` -> ``(B, 1, 17, 17)`` logits."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c1, c2, c3, c4, c5 = (_channels(n, width) for n in (96, 256, 384, 384, 256))
        self.features = nn.Sequential(
            nn.Conv2d(3, c1, 11, 2), nn.BatchNorm2d(c1, eps=1e-6, momentum=0.05), nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2),
            nn.Conv2d(c1, c2, 5, 1, groups=2), nn.BatchNorm2d(c2, eps=1e-6, momentum=0.05), nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2),
            nn.Conv2d(c2, c3, 3, 1), nn.BatchNorm2d(c3, eps=1e-6, momentum=0.05), nn.ReLU(inplace=True),
            nn.Conv2d(c3, c4, 3, 1, groups=2), nn.BatchNorm2d(c4, eps=1e-6, momentum=0.05), nn.ReLU(inplace=True),
            nn.Conv2d(c4, c5, 3, 1, groups=2),
        )
        self.bias = nn.Parameter(torch.zeros(1))
        self.width = width
        self.radius_px = 16.0
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
                assert m.bias is not None
                nn.init.zeros_(m.bias)

    def embed(self, image: torch.Tensor) -> torch.Tensor:
        """BGR 0..255 crops ``(B, 3, H, W)`` -> features; the /255 keeps the first BN's input tame."""
        return self.features(image / 255.0)

    def correlate(self, z_feat: torch.Tensor, x_feat: torch.Tensor) -> torch.Tensor:
        """Per-pair cross correlation as one grouped convolution, times 0.001, plus the bias."""
        b, c, h, w = x_feat.shape
        out = F.conv2d(x_feat.reshape(1, b * c, h, w), z_feat, groups=b)
        return out.reshape(b, 1, out.shape[-2], out.shape[-1]) * OUT_SCALE + self.bias

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self.correlate(self.embed(z), self.embed(x))


def labels(box_x: torch.Tensor, size: int, instance_px: int, radius_px: float) -> torch.Tensor:
    """``(B, 1, size, size)`` 1 / 0 labels: cells within ``radius_px`` of each target centre."""
    offsets = (torch.arange(size, dtype=box_x.dtype, device=box_x.device) - size // 2) * TOTAL_STRIDE
    pos = (instance_px - 1) / 2.0 + offsets
    dx = pos[None, None, :] - box_x[:, 0, None, None]
    dy = pos[None, :, None] - box_x[:, 1, None, None]
    return ((dx * dx + dy * dy) <= radius_px**2).to(box_x.dtype)[:, None]


def balanced_logistic_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean logistic loss with positives and negatives weighing half each (per batch)."""
    n_pos = target.sum().clamp(min=1.0)
    n_neg = (1.0 - target).sum().clamp(min=1.0)
    weight = target * (0.5 / n_pos) + (1.0 - target) * (0.5 / n_neg)
    return F.binary_cross_entropy_with_logits(logits, target, weight, reduction="sum")


class SiamFcTrainable:
    """``usvdash train siamfc``: the model, its loss, its export and its runtime tracker."""

    name = "siamfc"
    tracker = "siamfc"

    def pair_config(self, params: Mapping[str, Any]) -> PairConfig:
        p = model_params(params)
        return PairConfig(instance_px=p.instance_px, shift_px=p.shift_px, scale_jitter=p.scale_jitter,
                          max_gap_frames=p.max_gap_frames)

    def build(self, params: Mapping[str, Any]) -> SiamFcNet:
        p = model_params(params)
        net = SiamFcNet(p.width)
        net.radius_px = p.radius_px
        return net

    def loss(self, model: Any, batch: Mapping[str, Any]) -> torch.Tensor:
        logits = model(batch["z"], batch["x"])
        radius = float(getattr(model, "radius_px", 16.0))
        target = labels(batch["box_x"], logits.shape[-1], batch["x"].shape[-1], radius)
        return balanced_logistic_loss(logits, target)

    def export(self, model: Any, out_dir: Path) -> list[Path]:
        from usvdash.learn.export import export_siamfc

        return [export_siamfc(model, out_dir / "siamfc.onnx")]

    def tracker_factory(self, model: Any) -> Callable[[], Any]:
        from usvdash.pipeline.trackers.siamfc import Head, SiamFc, SiamFcParams

        net: SiamFcNet = model
        head = Head(OUT_SCALE, float(net.bias.detach().cpu()), TOTAL_STRIDE)
        device = next(net.parameters()).device

        def embed(blob: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return net.embed(torch.from_numpy(np.ascontiguousarray(blob)).to(device)).cpu().numpy()

        return lambda: SiamFc(SiamFcParams(), embed, head)


def trainable() -> SiamFcTrainable:
    """The ``siamfc`` entry of ``usvdash train`` (its settings: ``SiamFcModelParams`` via ``--param``)."""
    return SiamFcTrainable()
