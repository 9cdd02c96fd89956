"""LightFC (Li et al., Knowledge-Based Systems 2024) on onnxruntime: a light fully convolutional tracker.

Two graphs: the template branch (``lightfc_backbone_fp32.onnx``: 1x3x128x128 -> 1x96x8x8, run once at
init) and the tracking graph (template features + 1x3x256x256 search crop -> ``score_map`` 1x1x16x16,
``size_map`` 1x2x16x16, ``offset_map`` 1x2x16x16), W8A8-quantised; by default with its
activations as byte lookups (the same outputs, faster: ``lightfc_graph.py``). The decode follows the
deploy repository's own code:

- Crops: a square of side ``ceil(sqrt(w h) * factor)`` around the box centre (factor 2 for the
  template, 4 for the search region), resized to 128 or 256 by one affine warp, zero padding;
  RGB / 255 normalised by the ImageNet mean and std.
- Decode: ``r = score_map * hann(16) x hann(16)``; at the argmax cell ``(ix, iy)`` the centre is
  ``((ix, iy) + offset_map[:, iy, ix]) / 16`` and the size ``size_map[:, iy, ix]``, both as fractions
  of the search crop; mapped back to the frame around the previous centre, then clipped to the frame
  with a ``margin_px`` margin.

``score`` is the raw ``score_map`` maximum at the chosen cell (sigmoid, drops when the target is
hidden); ``ok`` is False below ``min_score``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np

from usvdash.pipeline.trackers.base import build_params, check_box, check_frame
from usvdash.pipeline.trackers.models import model_path
from usvdash.types import Box, TrackResult

BACKBONE = "lightfc_backbone_fp32.onnx"
TRACKING = "lightfc_tracking_w8a8.onnx"

_MEAN_RGB = np.array([0.485, 0.456, 0.406], dtype=np.float32)
_STD_RGB = np.array([0.229, 0.224, 0.225], dtype=np.float32)
# Normalisation on the BGR crop: (p / 255 - mean) / std = p * _GAIN + _BIAS, channel order reversed.
_GAIN_BGR = (1.0 / (255.0 * _STD_RGB))[::-1].copy()
_BIAS_BGR = (-_MEAN_RGB / _STD_RGB)[::-1].copy()


_GRAPHS = ("lut", "w8a8")


@dataclass(frozen=True)
class LightFcParams:
    """LightFC decode settings (the deploy repository's), the graph variant and thread count."""

    template_factor: float = 2.0
    search_factor: float = 4.0
    template_size: int = 128
    search_size: int = 256
    window: bool = True
    """Multiply the score map by a 16 x 16 Hann window before the argmax."""
    margin_px: float = 2.0
    """The box is clipped to the frame minus this margin."""
    min_score: float = 0.0
    """``ok`` is False when the score map's maximum is below this."""
    graph: Literal["lut", "w8a8"] = "lut"
    """lut: the published W8A8 graph with its activations as byte lookups (the same outputs to the
    bit, faster; built in memory with the ``onnx`` package, lightfc_graph.py); w8a8: the published
    graph as is."""
    threads: int = 1
    """onnxruntime intra-op threads. On the 2-core machine, 2 took 0.88 of 1's time while it was
    idle and longer while other jobs ran (bench/bench_speed_ratio.py); the live loop's other
    threads need a core too, so 1."""

    def __post_init__(self) -> None:
        if self.graph not in _GRAPHS:
            raise ValueError(f"graph must be one of {', '.join(map(repr, _GRAPHS))}, got {self.graph!r}")
        if not (self.template_factor > 0 and self.search_factor > 0):
            raise ValueError(
                f"template_factor and search_factor must be > 0, got {self.template_factor}, {self.search_factor}"
            )
        if (self.template_size, self.search_size) != (128, 256):
            raise ValueError(
                f"template_size/search_size are fixed by the ONNX files at 128/256, "
                f"got {self.template_size}/{self.search_size}"
            )
        if not 0.0 <= self.min_score <= 1.0:
            raise ValueError(f"min_score must be in [0, 1], got {self.min_score}")
        if self.threads < 1 or self.margin_px < 0:
            raise ValueError(f"threads must be >= 1 and margin_px >= 0, got {self.threads}, {self.margin_px}")


def crop_blob(image: np.ndarray, center: tuple[float, float], side_px: float, out_px: int) -> np.ndarray:
    """The normalised RGB 1x3xNxN blob of the square ``side_px`` around ``center`` (zero padding).

    Output pixel ``u`` samples ``x = cx - side/2 + (u + 0.5) side / out - 0.5`` (pixel-centre mapping,
    as ``cv2.resize`` of the cropped patch).
    """
    k = side_px / out_px
    x0 = center[0] - side_px / 2.0 + 0.5 * k - 0.5
    y0 = center[1] - side_px / 2.0 + 0.5 * k - 0.5
    m = np.array([[k, 0.0, x0], [0.0, k, y0]])
    patch = cv2.warpAffine(image, m, (out_px, out_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=(0.0, 0.0, 0.0))
    blob = patch.astype(np.float32) * _GAIN_BGR + _BIAS_BGR  # H x W x BGR
    return np.ascontiguousarray(blob[:, :, ::-1].transpose(2, 0, 1)[np.newaxis])


def session(model: str | bytes, threads: int) -> Any:
    """An onnxruntime CPU session with ``threads`` intra-op threads and no idle spinning."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads, opts.inter_op_num_threads = threads, 1
    opts.log_severity_level = 3
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])


class LightFc:
    """LightFC tracker (see the module docstring for the decode)."""

    def __init__(self, params: LightFcParams) -> None:
        self.params = p = params
        self._backbone = session(str(model_path(BACKBONE)), p.threads)
        tracking_path = str(model_path(TRACKING))
        if p.graph == "lut":
            from usvdash.pipeline.trackers.lightfc_graph import lookup_tracking_graph

            self._tracking = session(lookup_tracking_graph(tracking_path), p.threads)
        else:
            self._tracking = session(tracking_path, p.threads)
        hann = np.hanning(18)[1:-1]  # 16 points, none zero (torch.hann_window(16, periodic=False) has 0 ends)
        self._window = np.outer(hann, hann).astype(np.float32) if p.window else None
        self._features: np.ndarray | None = None
        self._center = (0.0, 0.0)
        self._size = (1.0, 1.0)
        self._shape: tuple[int, ...] | None = None
        self.last_maps: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        """The last ``(score, size, offset)`` maps, for calibration and tests."""

    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = check_frame(frame)
        box = check_box(box, frame.shape)
        p = self.params
        self._center, self._size = box.center, (box.w, box.h)
        side = math.ceil(math.sqrt(box.w * box.h) * p.template_factor)
        z = crop_blob(frame, self._center, side, p.template_size)
        self._features = self._backbone.run(None, {"template": z})[0]
        self._shape = frame.shape

    def template_blob(self, frame: np.ndarray, box: Box) -> np.ndarray:
        """The template crop of ``box`` (for tests and calibration)."""
        side = math.ceil(math.sqrt(box.w * box.h) * self.params.template_factor)
        return crop_blob(frame, box.center, side, self.params.template_size)

    def search_side(self) -> float:
        return float(math.ceil(math.sqrt(self._size[0] * self._size[1]) * self.params.search_factor))

    def update(self, frame: np.ndarray) -> TrackResult:
        if self._features is None:
            raise RuntimeError("tracker 'lightfc': call init(frame, box) before update(frame)")
        frame = check_frame(frame)
        if frame.shape != self._shape:
            raise ValueError(f"frame shape {frame.shape} differs from the init frame's {self._shape}")
        p = self.params
        side = self.search_side()
        x = crop_blob(frame, self._center, side, p.search_size)
        score_map, size_map, offset_map = self._tracking.run(
            None, {"template_features": self._features, "search": x}
        )
        self.last_maps = (score_map[0, 0], size_map[0], offset_map[0])
        box, score = self._decode(score_map[0, 0], size_map[0], offset_map[0], side, frame.shape)
        self._center, self._size = box.center, (box.w, box.h)
        return TrackResult(box, score, score >= p.min_score)

    def _decode(
        self, score: np.ndarray, size: np.ndarray, offset: np.ndarray, side: float, shape: tuple[int, ...]
    ) -> tuple[Box, float]:
        n = score.shape[0]
        response = score * self._window if self._window is not None else score
        iy, ix = divmod(int(np.argmax(response)), n)
        cx = (ix + float(offset[0, iy, ix])) / n
        cy = (iy + float(offset[1, iy, ix])) / n
        w, h = float(size[0, iy, ix]) * side, float(size[1, iy, ix]) * side
        cx_px = self._center[0] + (cx - 0.5) * side
        cy_px = self._center[1] + (cy - 0.5) * side
        return _clip(Box(cx_px - w / 2.0, cy_px - h / 2.0, w, h), shape, self.params.margin_px), float(score[iy, ix])


def _clip(box: Box, shape: tuple[int, ...], margin_px: float) -> Box:
    """The deploy code's clip: corners kept inside the frame minus ``margin_px``, at least 1 px wide/high."""
    height_px, width_px = shape[:2]
    x1 = min(max(box.x, 0.0), width_px - margin_px)
    y1 = min(max(box.y, 0.0), height_px - margin_px)
    x2 = min(max(box.x + box.w, margin_px), float(width_px))
    y2 = min(max(box.y + box.h, margin_px), float(height_px))
    return Box(float(x1), float(y1), float(max(x2 - x1, 1.0)), float(max(y2 - y1, 1.0)))


def make_lightfc(**params: Any) -> LightFc:
    """LightFC on onnxruntime (W8A8 tracking graph, activations as lookups by default); params: LightFcParams."""
    return LightFc(build_params(LightFcParams, params, "lightfc"))
