"""NanoTrack v2 written in torch, its weights read from the published ONNX pair and written back.

The published files (``nanotrack_v2_backbone.onnx``, ``nanotrack_v2_head.onnx``) are simplified
exports: batch norm is already folded into the convolutions, so every layer here is a plain
``Conv2d`` with a bias (nothing is folded by us, nothing needs unfolding before training). The
modules carry the names of the original PyTorch model (``features.4.conv.3``, ``corr_pw_cls.CA_layer.fc1``,
``cls_pw_tower.5``), which the ONNX node names keep (``/features/features.4/conv/conv.3/Conv``);
weights are matched by those names, so a layer cannot silently take another's tensor.

- Backbone: a MobileNetV3-style stack (stride 16): a 3x3/2 stem with hard-swish, then eight
  inverted-residual blocks (expand 1x1, depthwise kxk, optional squeeze-excite, project 1x1;
  residual when stride 1 and channels match). 127 -> 48x8x8 (template), 255 -> 48x16x16 (search).
- Head: per branch (cls, reg) a pixel-wise correlation ``corr[i, p] = <k_i, s_p>`` of the 1x1-projected
  template cells ``k_i`` (64 of them) and search cells ``s_p``, a channel attention, then six
  (depthwise 3x3, pointwise 1x1, ReLU6) layers; ``cls`` gives 2 logits per cell, ``reg`` gives
  ``exp(.)`` distances (l, t, r, b) in search-crop pixels.

``export_onnx`` writes trained weights into a copy of the original graph, so the new files have
exactly the original's inputs, outputs, shapes and operators (cv2.TrackerNano and usvdash's
onnxruntime pipeline load them unchanged).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from torch import nn
from torch.nn import functional as F  # noqa: N812

TEMPLATE_PX = 127
SEARCH_PX = 255
SCORE_SIZE = 16
STRIDE_PX = 16

# (expand channels or None, out channels, kernel, stride, squeeze channels or None, activation)
_BLOCKS: tuple[tuple[int | None, int, int, int, int | None, str], ...] = (
    (None, 16, 3, 2, 8, "relu"),
    (72, 24, 3, 2, None, "relu"),
    (88, 24, 3, 1, None, "relu"),
    (96, 40, 5, 2, 24, "hswish"),
    (240, 40, 5, 1, 64, "hswish"),
    (240, 40, 5, 1, 64, "hswish"),
    (120, 48, 5, 1, 32, "hswish"),
    (144, 48, 5, 1, 40, "hswish"),
)
"""Blocks ``features.1`` .. ``features.8``, read off the ONNX graph."""


def _act(name: str) -> nn.Module:
    return nn.ReLU() if name == "relu" else nn.Hardswish()


class SqueezeExcite(nn.Module):
    """``x * hardsigmoid(fc2(relu(fc1(mean(x)))))``, the graph's GAP -> Gemm -> ReLU -> Gemm -> HardSigmoid."""

    def __init__(self, channels: int, squeeze: int) -> None:
        super().__init__()
        self.fc = nn.Sequential(nn.Linear(channels, squeeze), nn.ReLU(), nn.Linear(squeeze, channels),
                                nn.Hardsigmoid())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.fc(x.mean(dim=(2, 3)))[:, :, None, None]


class InvertedResidual(nn.Module):
    """One MobileNetV3 block; ``conv`` indices follow the original (BN slots are identities)."""

    def __init__(self, c_in: int, expand: int | None, c_out: int, kernel: int, stride: int,
                 squeeze: int | None, act: str) -> None:
        super().__init__()
        pad = kernel // 2
        self.residual = stride == 1 and c_in == c_out
        layers: list[nn.Module]
        if expand is None:  # features.1: depthwise, act, SE, project
            layers = [nn.Conv2d(c_in, c_in, kernel, stride, pad, groups=c_in), nn.Identity(), _act(act),
                      SqueezeExcite(c_in, squeeze) if squeeze else nn.Identity(),
                      nn.Conv2d(c_in, c_out, 1), nn.Identity()]
        else:  # expand, act, depthwise, (BN), SE, act, project
            layers = [nn.Conv2d(c_in, expand, 1), nn.Identity(), _act(act),
                      nn.Conv2d(expand, expand, kernel, stride, pad, groups=expand), nn.Identity(),
                      SqueezeExcite(expand, squeeze) if squeeze else nn.Identity(), _act(act),
                      nn.Conv2d(expand, c_out, 1), nn.Identity()]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.conv(x)
        return x + y if self.residual else y


class Backbone(nn.Module):
    """NanoTrack v2 backbone: ``(B, 3, N, N)`` BGR 0..255 -> ``(B, 48, N / 16, N / 16)``."""

    def __init__(self) -> None:
        super().__init__()
        blocks: list[nn.Module] = [nn.Sequential(nn.Conv2d(3, 16, 3, 2, 1), nn.Identity(), nn.Hardswish())]
        c_in = 16
        for expand, c_out, kernel, stride, squeeze, act in _BLOCKS:
            blocks.append(InvertedResidual(c_in, expand, c_out, kernel, stride, squeeze, act))
            c_in = c_out
        self.features = nn.Sequential(*blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.features(x)


class _ChannelAttention(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.fc1 = nn.Conv2d(channels, channels, 1)
        self.fc2 = nn.Conv2d(channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        w = torch.sigmoid(self.fc2(F.relu(self.fc1(x.mean(dim=(2, 3), keepdim=True)))))
        return x * w


class PixelwiseCorrelation(nn.Module):
    """``corr[b, i, p] = sum_c k[b, c, i] s[b, c, p]`` over the 64 template cells i, then channel attention."""

    def __init__(self, channels: int = 48, template_cells: int = 64) -> None:
        super().__init__()
        self.conv_kernel = nn.Sequential(nn.Conv2d(channels, channels, 1))
        self.conv_search = nn.Sequential(nn.Conv2d(channels, channels, 1))
        self.CA_layer = _ChannelAttention(template_cells)  # noqa: N815 (the original's name)

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        k = self.conv_kernel(z).flatten(2)  # B, C, 64
        s = self.conv_search(x)
        b, c, h, w = s.shape
        corr = torch.bmm(k.transpose(1, 2), s.flatten(2)).reshape(b, -1, h, w)
        return self.CA_layer(corr)


def _tower(c_in: int = 64, width: int = 96, depth: int = 6) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(depth):
        c = c_in if i == 0 else width
        layers += [nn.Conv2d(c, c, 3, 1, 1, groups=c, bias=False), nn.Conv2d(c, width, 1), nn.Identity(),
                   nn.ReLU6()]
    return nn.Sequential(*layers)


class Head(nn.Module):
    """NanoTrack v2 neck + head: (template 48x8x8, search 48x16x16) -> (cls 2x16x16, loc 4x16x16)."""

    def __init__(self) -> None:
        super().__init__()
        self.corr_pw_reg = PixelwiseCorrelation()
        self.corr_pw_cls = PixelwiseCorrelation()
        self.cls_pw_tower = _tower()
        self.bbox_pw_tower = _tower()
        self.cls_pred = nn.Sequential(nn.Conv2d(96, 2, 1))
        self.bbox_pred = nn.Sequential(nn.Conv2d(96, 4, 1))

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        cls = self.cls_pred(self.cls_pw_tower(self.corr_pw_cls(z, x)))
        loc = torch.exp(self.bbox_pred(self.bbox_pw_tower(self.corr_pw_reg(z, x))))
        return cls, loc


class NanoTrackV2(nn.Module):
    """Backbone + head; ``forward(z_crop, x_crop)`` gives the maps the tracker decodes."""

    def __init__(self) -> None:
        super().__init__()
        self.backbone = Backbone()
        self.head = Head()

    def forward(self, z_crop: torch.Tensor, x_crop: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.backbone(z_crop), self.backbone(x_crop))


# ---------------------------------------------------------------- ONNX <-> torch
def module_path(node_name: str) -> str:
    """``/features/features.4/conv/conv.3/Conv`` -> ``features.4.conv.3`` (torch.onnx scope names)."""
    path: list[str] = []
    for part in node_name.strip("/").split("/")[:-1]:
        if path and part.startswith(path[-1] + "."):
            path[-1] = part  # a Sequential child: "features" then "features.4"
        else:
            path.append(part)
    return ".".join(path)


def _parametric_nodes(graph: onnx.GraphProto) -> Iterator[tuple[str, list[str]]]:
    """(module path, [weight initializer, bias initializer?]) per Conv / Gemm node."""
    for node in graph.node:
        if node.op_type in ("Conv", "Gemm"):
            yield module_path(node.name), list(node.input[1:])


def load_onnx_weights(module: nn.Module, path: Path) -> None:
    """Copy every Conv / Gemm initializer of the ONNX file into the same-named torch layer.

    Raises ValueError when a layer is missing, a shape differs, or a torch parameter is left unset.
    """
    graph = onnx.load(str(path)).graph
    inits = {t.name: numpy_helper.to_array(t) for t in graph.initializer}
    layers = dict(module.named_modules())
    unset = {name for name, _ in module.named_parameters()}
    for mod_path, names in _parametric_nodes(graph):
        layer = layers.get(mod_path)
        if layer is None:
            raise ValueError(f"{path.name}: layer '{mod_path}' has no torch module")
        for attr, init_name in zip(("weight", "bias"), names, strict=False):
            param = getattr(layer, attr)
            value = torch.from_numpy(inits[init_name].copy())
            if param is None or tuple(param.shape) != tuple(value.shape):
                raise ValueError(f"{path.name}: {mod_path}.{attr} shape "
                                 f"{None if param is None else tuple(param.shape)} != {tuple(value.shape)}")
            with torch.no_grad():
                param.copy_(value)
            unset.discard(f"{mod_path}.{attr}")
    if unset:
        raise ValueError(f"{path.name}: torch parameters with no ONNX initializer: {sorted(unset)}")


def from_onnx(backbone: Path, head: Path) -> NanoTrackV2:
    """A NanoTrackV2 holding the weights of a published (or exported) ONNX pair."""
    model = NanoTrackV2()
    load_onnx_weights(model.backbone, backbone)
    load_onnx_weights(model.head, head)
    return model.eval()


def _write_weights(module: nn.Module, original: Path, out: Path) -> None:
    proto = onnx.load(str(original))
    layers = dict(module.named_modules())
    by_name = {t.name: t for t in proto.graph.initializer}
    for mod_path, names in _parametric_nodes(proto.graph):
        layer = layers[mod_path]
        for attr, init_name in zip(("weight", "bias"), names, strict=False):
            value = getattr(layer, attr).detach().cpu().numpy().astype(np.float32)
            by_name[init_name].CopyFrom(numpy_helper.from_array(value, init_name))
    proto.producer_name, proto.producer_version = "usvdash", "nanotrack_torch"
    onnx.checker.check_model(proto)
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(proto, str(out))


def export_onnx(model: NanoTrackV2, originals: tuple[Path, Path], outs: tuple[Path, Path]) -> None:
    """Write ``model``'s weights into copies of the original (backbone, head) graphs at ``outs``."""
    _write_weights(model.backbone, originals[0], outs[0])
    _write_weights(model.head, originals[1], outs[1])
