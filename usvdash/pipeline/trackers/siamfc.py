"""SiamFC-3s (Bertinetto et al. 2016) on onnxruntime: the embedding as ONNX, the rest in numpy.

The embedding network (``usvdash train siamfc``, ``usvdash/learn/siamfc.py``) maps a BGR 0..255
crop to a feature map; the response is the cross correlation of the template's features with the
search crop's, ``r = scale * (phi(z) * phi(x)) + bias`` (17 x 17 for 127 / 255 crops, stride 8;
``scale``/``bias`` are stored in the ONNX file's metadata). Tracking as published (the SiamFC-3s
settings of siamfc-pytorch):

- Crops: ``p = context (w + h)``, template side ``s_z = sqrt((w + p)(h + p))`` -> 127, search side
  ``s_x = s_z 255 / 127`` -> 255, padded with the frame's mean colour (init frame).
- Three scales ``1.0375^{-1, 0, 1}`` of ``s_x``; each response upsampled x16 (bicubic); the two
  outer ones multiplied by ``scale_penalty`` 0.9745; the best scale's map, min-subtracted and
  sum-normalised, is blended with a Hann window (``window_influence`` 0.176); its argmax moves the
  centre by ``(u - (U - 1) / 2) stride / 16 * s_x f / 255``; sizes move by ``1 - lr + lr f``
  (``scale_lr`` 0.59).

``score`` is ``sigmoid`` of the best raw response (the training loss is logistic, so it reads as
the network's probability that the target is there).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from usvdash.pipeline.trackers.base import build_params, check_box, check_frame
from usvdash.pipeline.trackers.models import model_path
from usvdash.pipeline.trackers.nanotrack3 import crop
from usvdash.types import Box, TrackResult

MODEL = "siamfc.onnx"
"""The shipped model file (trained here; its card is ``siamfc.json`` beside it)."""

Embed = Callable[[np.ndarray], np.ndarray]
"""``(N, 3, H, W)`` float32 BGR 0..255 crops -> ``(N, C, h, w)`` float32 features."""


@dataclass(frozen=True)
class SiamFcParams:
    """SiamFC-3s tracking settings (the published ones) and the model file."""

    model: str = ""
    """Path of an exported embedding (``usvdash train siamfc --out DIR``: DIR/export/siamfc.onnx);
    empty: the shipped ``siamfc.onnx`` from the model folders."""
    context: float = 0.5
    exemplar_px: int = 127
    instance_px: int = 255
    scale_step: float = 1.0375
    scale_num: int = 3
    scale_penalty: float = 0.9745
    scale_lr: float = 0.59
    window_influence: float = 0.176
    response_up: int = 16
    min_size_px: float = 4.0
    min_score: float = 0.0
    """``ok`` is False when the score is below this (0: never)."""
    threads: int = 1

    def __post_init__(self) -> None:
        if self.scale_num < 1 or self.scale_num % 2 == 0:
            raise ValueError(f"scale_num must be odd and >= 1, got {self.scale_num}")
        for name in ("scale_lr", "window_influence", "scale_penalty", "min_score"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.scale_step < 1.0 or self.response_up < 1 or self.threads < 1:
            raise ValueError(f"scale_step must be >= 1 and response_up, threads >= 1, "
                             f"got {self.scale_step}, {self.response_up}, {self.threads}")
        if not 0 < self.exemplar_px <= self.instance_px:
            raise ValueError(f"exemplar_px must be in 1..instance_px, got {self.exemplar_px}")


@dataclass(frozen=True)
class Head:
    """The correlation's output adjust and the embedding's total stride."""

    scale: float = 0.001
    bias: float = 0.0
    stride: int = 8


def xcorr(z_feat: np.ndarray, x_feat: np.ndarray, head: Head) -> np.ndarray:
    """``(C, k, k)`` template features against ``(N, C, H, W)`` search features -> ``(N, H-k+1, W-k+1)``."""
    k_h, k_w = z_feat.shape[1:]
    windows = np.lib.stride_tricks.sliding_window_view(x_feat, (k_h, k_w), axis=(2, 3))
    return np.einsum("ncijkl,ckl->nij", windows, z_feat, optimize=True) * head.scale + head.bias


def onnx_embed(path: str | Path, threads: int = 1) -> tuple[Embed, Head]:
    """An onnxruntime session of the exported embedding and the head stored in its metadata."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads, opts.inter_op_num_threads = threads, 1
    opts.log_severity_level = 3
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    meta = sess.get_modelmeta().custom_metadata_map
    head = Head(float(meta.get("xcorr_scale", 0.001)), float(meta.get("xcorr_bias", 0.0)),
                int(meta.get("total_stride", 8)))
    name = sess.get_inputs()[0].name

    def embed(blob: np.ndarray) -> np.ndarray:
        return np.asarray(sess.run(None, {name: np.ascontiguousarray(blob, dtype=np.float32)})[0])

    return embed, head


class SiamFc:
    """SiamFC-3s tracker on an embedding function (see the module docstring)."""

    def __init__(self, params: SiamFcParams, embed: Embed, head: Head) -> None:
        self.params = p = params
        self._embed, self._head = embed, head
        self._factors = p.scale_step ** (np.arange(p.scale_num) - p.scale_num // 2)
        self._z_feat: np.ndarray | None = None
        self._center = np.zeros(2)
        self._size = np.ones(2)
        self._z_side = self._x_side = 1.0
        self._fill = np.zeros(3)
        self._shape: tuple[int, ...] | None = None
        self._window: np.ndarray | None = None
        self.last_response: np.ndarray | None = None
        """The last chosen (upsampled, un-windowed) response map, for tests."""

    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = check_frame(frame)
        box = check_box(box, frame.shape)
        p = self.params
        self._center = np.array(box.center, dtype=np.float64)
        self._size = np.array([box.w, box.h], dtype=np.float64)
        pad = p.context * float(self._size.sum())
        self._z_side = math.sqrt((self._size[0] + pad) * (self._size[1] + pad))
        self._x_side = self._z_side * p.instance_px / p.exemplar_px
        self._fill = frame.reshape(-1, 3).mean(axis=0)
        self._z_feat = self._embed(crop(frame, self._center, self._z_side, p.exemplar_px, self._fill))[0]
        self._shape = frame.shape

    def update(self, frame: np.ndarray) -> TrackResult:
        if self._z_feat is None:
            raise RuntimeError("tracker 'siamfc': call init(frame, box) before update(frame)")
        frame = check_frame(frame)
        if frame.shape != self._shape:
            raise ValueError(f"frame shape {frame.shape} differs from the init frame's {self._shape}")
        p = self.params
        blobs = np.concatenate([crop(frame, self._center, self._x_side * f, p.instance_px, self._fill)
                                for f in self._factors])
        raw = xcorr(self._z_feat, self._embed(blobs), self._head)
        n = raw.shape[1]
        up = n * p.response_up
        responses = np.stack([cv2.resize(r, (up, up), interpolation=cv2.INTER_CUBIC) for r in raw])
        mid = p.scale_num // 2
        penalty = np.full(p.scale_num, p.scale_penalty)
        penalty[mid] = 1.0
        best = int(np.argmax(responses.reshape(p.scale_num, -1).max(axis=1) * penalty))
        response = responses[best]
        self.last_response = response
        score = 1.0 / (1.0 + math.exp(-float(raw[best].max())))
        r = response - response.min()
        r /= r.sum() + 1e-16
        r = (1.0 - p.window_influence) * r + p.window_influence * self._hann(up)
        iy, ix = np.unravel_index(int(np.argmax(r)), r.shape)
        disp = (np.array([ix, iy], dtype=np.float64) - (up - 1) / 2.0) * self._head.stride / p.response_up
        factor = float(self._factors[best])
        self._center = self._center + disp * self._x_side * factor / p.instance_px
        scale = 1.0 - p.scale_lr + p.scale_lr * factor
        height_px, width_px = frame.shape[:2]
        self._size = np.clip(self._size * scale, p.min_size_px, [width_px, height_px])
        self._z_side *= scale
        self._x_side *= scale
        self._center = np.clip(self._center, 0.0, [width_px, height_px])
        w, h = self._size
        box = Box(float(self._center[0] - w / 2), float(self._center[1] - h / 2), float(w), float(h))
        return TrackResult(box, score, score >= p.min_score)

    def _hann(self, up: int) -> np.ndarray:
        if self._window is None or self._window.shape[0] != up:
            hann = np.hanning(up)
            window = np.outer(hann, hann)
            self._window = window / window.sum()
        return self._window


def make_siamfc(**params: Any) -> SiamFc:
    """SiamFC-3s on onnxruntime; params: SiamFcParams (``model``: an exported embedding)."""
    p = build_params(SiamFcParams, params, "siamfc")
    path = Path(p.model).expanduser() if p.model else model_path(MODEL)
    if not path.is_file():
        from usvdash.errors import ConfigError

        raise ConfigError(f"tracker 'siamfc' parameter 'model': no file at {path}")
    embed, head = onnx_embed(path, p.threads)
    return SiamFc(p, embed, head)
