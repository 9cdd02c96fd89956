"""NanoTrack v3: the Siamese tracking algorithm written out here, on the published ONNX pair.

cv2.TrackerNano cannot load v3 (its head emits 15 x 15 maps), so the pre/post-processing is ours
(after SiamRPN++/NanoTrack, HonglinChu/SiamTrackers; hyper-parameters as published):

- Context: with the target size ``(w, h)`` and ``p = context_amount (w + h)``, the exemplar side is
  ``s_z = sqrt((w + p)(h + p))``, the search side ``s_x = s_z * instance / exemplar``, and the
  image-to-crop scale ``k = exemplar / s_z``. Crops are BGR float32 0..255, centred on the target,
  padded with the image's mean colour, resized to 127 (template, once) or 255 (search).
- Maps: score ``= softmax(cls)[1]`` on the S x S grid (S = 15); point ``(px, py) = stride (i - S // 2)``
  (crop pixels from the centre) regresses distances ``(l, t, r, b)`` to the box edges.
- Penalties: with ``change(r) = max(r, 1/r)`` and ``sz(w, h) = sqrt((w + a)(h + a)), a = (w + h)/2``,
  ``s_c = change(sz(w', h') / sz(k w, k h))``, ``r_c = change((w / h) / (w' / h'))``,
  ``penalty = exp(-(r_c s_c - 1) penalty_k)``; ``pscore = (1 - wi) penalty score + wi hanning``.
- Smoothing: at the best cell, ``lr = penalty * score * lr_base`` and the size moves
  ``size <- (1 - lr) size + lr size'``; the centre moves to the cell's box centre.

Confidence: the published score saturates near 1 even on open water, so the reported score is
the best cell's logit margin ``m = cls[1] - cls[0]`` relative to the target's usual margin,
``score = min(m / m_ref, 1)``, with ``m_ref`` an average (rate ``margin_lr``) over frames the loss
detector accepts, started on the init frame. Measured on boat1: ``m`` ~10-15 on the boat,
~4-6 when it is hidden.

Re-acquisition (``reacquire.py``): while the shared loss detector says lost, the normal windowed
search goes on and its result is what ``update`` reports, as with ``reacquire=False``. Besides, the
search is repeated (every ``reacquire_every``-th frame) on a ``reacquire_grid x reacquire_grid``
set of crops around the predicted position (at the last good box's scale, so the features match)
without the cosine window; the most confident cell is a candidate, and the track re-centres on it
only once ``Reacquirer.verify`` has accepted it (confidence, motion gate, appearance against the
first and last confirmed boxes, agreement over ``verify.confirm_frames`` checks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np

from usvdash.pipeline.trackers.base import build_params, check_box, check_frame
from usvdash.pipeline.trackers.loss import LossDetector, LossParams
from usvdash.pipeline.trackers.models import model_path
from usvdash.pipeline.trackers.reacquire import ReacquireParams, Reacquirer
from usvdash.types import Box, TrackResult

BACKBONE = "nanotrack_v3_backbone.onnx"
HEAD = "nanotrack_v3_head.onnx"


@dataclass(frozen=True)
class NanoTrack3Params:
    """Published NanoTrack v3 tracking hyper-parameters, plus usvdash's re-acquisition settings."""

    context_amount: float = 0.5
    exemplar_size: int = 127
    instance_size: int = 255
    stride: int = 16
    score_size: int = 15
    window_influence: float = 0.455
    penalty_k: float = 0.138
    lr: float = 0.348
    min_size_px: float = 10.0
    engine: Literal["onnxruntime", "opencv"] = "onnxruntime"
    """Runs the search branch: onnxruntime (faster here) or cv2.dnn. The template always uses
    cv2.dnn: the file declares a fixed 255 x 255 input, which onnxruntime enforces."""
    threads: int = 2
    reacquire: bool = True
    reacquire_grid: int = 3
    reacquire_every: int = 2
    """While lost, the grid search runs on every n-th frame (it costs ``reacquire_grid ** 2`` searches)."""
    verify: ReacquireParams = ReacquireParams()
    """The tests a re-acquisition candidate passes before the track moves to it."""
    margin_lr: float = 0.1
    loss: LossParams = LossParams(min_score=0.6)

    def __post_init__(self) -> None:
        if self.engine not in ("onnxruntime", "opencv"):
            raise ValueError(f"engine must be 'onnxruntime' or 'opencv', got {self.engine!r}")
        if isinstance(self.loss, dict):
            object.__setattr__(self, "loss", LossParams(**self.loss))
        if isinstance(self.verify, dict):
            object.__setattr__(self, "verify", ReacquireParams(**self.verify))
        for name in ("context_amount", "window_influence", "lr", "margin_lr"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.reacquire_grid < 1 or self.threads < 1 or self.reacquire_every < 1:
            raise ValueError(
                f"reacquire_grid, reacquire_every and threads must be >= 1, "
                f"got {self.reacquire_grid}, {self.reacquire_every}, {self.threads}"
            )


def crop(image: np.ndarray, center: np.ndarray, side_px: float, out_px: int, fill: np.ndarray) -> np.ndarray:
    """The square of side ``side_px`` centred on ``center``, resized to ``out_px``, as a 1x3xNxN blob.

    One affine warp does crop, resize and mean-colour padding: output pixel ``u`` samples
    ``x = cx + (u - (out_px - 1)/2) * side_px / out_px``.
    """
    k = side_px / out_px
    half = (out_px - 1) / 2.0
    m = np.array([[k, 0.0, center[0] - half * k], [0.0, k, center[1] - half * k]])
    patch = cv2.warpAffine(
        image, m, (out_px, out_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT, borderValue=tuple(float(v) for v in fill),
    )
    return np.ascontiguousarray(patch.transpose(2, 0, 1)[np.newaxis], dtype=np.float32)


class _Nets:
    """The two ONNX networks: template features once, then search features + head per frame."""

    def __init__(self, p: NanoTrack3Params, files: tuple[str, str]) -> None:
        backbone, head = (str(model_path(f)) for f in files)
        self._cv_backbone = cv2.dnn.readNet(backbone)
        self._engine = p.engine
        if p.engine == "onnxruntime":
            import onnxruntime as ort

            opts = ort.SessionOptions()
            opts.intra_op_num_threads, opts.inter_op_num_threads = p.threads, 1
            opts.log_severity_level = 3
            # Two sessions run back to back: spinning idle threads of one would starve the other.
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
            providers = ["CPUExecutionProvider"]
            self._ort_backbone = ort.InferenceSession(backbone, opts, providers=providers)
            self._ort_head = ort.InferenceSession(head, opts, providers=providers)
        else:
            self._cv_head = cv2.dnn.readNet(head)
        self.template: np.ndarray | None = None

    def set_template(self, z_crop: np.ndarray) -> None:
        self._cv_backbone.setInput(z_crop)
        self.template = np.ascontiguousarray(self._cv_backbone.forward(), dtype=np.float32)

    def search(self, x_crop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cls 2xSxS, loc 4xSxS) for one search crop."""
        assert self.template is not None, "set_template() comes first"
        if self._engine == "onnxruntime":
            x_feat = self._ort_backbone.run(None, {"input": x_crop})[0]
            cls, loc = self._ort_head.run(None, {"input1": self.template, "input2": x_feat})
        else:
            self._cv_backbone.setInput(x_crop)
            x_feat = self._cv_backbone.forward()
            self._cv_head.setInput(self.template, "input1")
            self._cv_head.setInput(x_feat, "input2")
            cls, loc = self._cv_head.forward(["output1", "output2"])
        return cls[0], loc[0]


@dataclass(frozen=True)
class _Search:
    """One search crop's outcome: maps flattened over the S x S grid, boxes in crop pixels."""

    center: np.ndarray
    score: np.ndarray
    margin: np.ndarray
    pred: np.ndarray
    penalty: np.ndarray
    best: int


class NanoTrack3:
    """NanoTrack v3 tracker (see the module docstring for the algorithm).

    ``files`` (backbone, head) may name another NanoTrack pair with the same interface: the v2
    pair runs here with ``score_size=16`` (``make_tracker("nanotrack", engine="onnxruntime")``).
    """

    def __init__(self, params: NanoTrack3Params, files: tuple[str, str] = (BACKBONE, HEAD)) -> None:
        self.params = p = params
        self._nets = _Nets(p, files)
        hanning = np.hanning(p.score_size)
        self._window = np.outer(hanning, hanning).ravel()
        offsets = p.stride * (np.arange(p.score_size) - p.score_size // 2)
        px, py = np.meshgrid(offsets, offsets)
        self._points = np.stack([px.ravel(), py.ravel()]).astype(np.float32)  # 2 x S*S
        self._center = np.zeros(2)
        self._size = np.ones(2)
        self._mean_bgr = np.zeros(3)
        self._margin_ref = 1.0
        self._shape: tuple[int, ...] | None = None
        self.loss = LossDetector(p.loss)
        self.reacquirer = Reacquirer(p.verify)
        self.reacquired = 0
        """How many times a verified candidate moved the track."""

    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = check_frame(frame)
        box = check_box(box, frame.shape)
        p = self.params
        self._center = np.array([box.x + (box.w - 1) / 2.0, box.y + (box.h - 1) / 2.0])
        self._size = np.array([box.w, box.h], dtype=np.float64)
        self._mean_bgr = frame.reshape(-1, 3).mean(axis=0)
        self._shape = frame.shape
        z_crop = crop(frame, self._center, round(self._context_side()), p.exemplar_size, self._mean_bgr)
        self._nets.set_template(z_crop)
        s_z = self._context_side()
        first = self._search(frame, self._center, s_z * p.instance_size / p.exemplar_size,
                             p.exemplar_size / s_z, windowed=True)
        self._margin_ref = max(float(first.margin[first.best]), 1e-3)
        self.loss.reset(box, frame)
        self.reacquirer.reset(frame, box)

    def update(self, frame: np.ndarray) -> TrackResult:
        if self._shape is None:
            raise RuntimeError("tracker 'nanotrack3': call init(frame, box) before update(frame)")
        frame = check_frame(frame)
        if frame.shape != self._shape:
            raise ValueError(f"frame shape {frame.shape} differs from the init frame's {self._shape}")
        p = self.params
        s_z = self._context_side()
        scale_z = p.exemplar_size / s_z
        s_x = s_z * p.instance_size / p.exemplar_size
        found = self._search(frame, self._center, s_x, scale_z, windowed=True)
        result = self._commit(frame, found, scale_z)
        if self.loss.lost and p.reacquire and self.loss.frames_since_good % p.reacquire_every == 0:
            result = self._reacquire(frame, result) or result
        self.loss.update(result, frame)
        if not self.loss.lost and self.loss.last_good_box is result.box and result.box is not None:
            m = float(found.margin[found.best])
            self._margin_ref += p.margin_lr * (m - self._margin_ref)
            self.reacquirer.confirm(frame, result.box)
        return result

    def _context_side(self) -> float:
        p = self.params
        pad = p.context_amount * float(np.sum(self._size))
        return math.sqrt((self._size[0] + pad) * (self._size[1] + pad))

    def _search(
        self, frame: np.ndarray, center: np.ndarray, s_x: float, scale_z: float, *, windowed: bool
    ) -> _Search:
        p = self.params
        cls, loc = self._nets.search(crop(frame, center, round(s_x), p.instance_size, self._mean_bgr))
        logits = cls.reshape(2, -1)
        margin = logits[1] - logits[0]
        score = 1.0 / (1.0 + np.exp(-margin))  # softmax(cls)[1]
        loc = loc.reshape(4, -1)
        x1, y1 = self._points[0] - loc[0], self._points[1] - loc[1]
        x2, y2 = self._points[0] + loc[2], self._points[1] + loc[3]
        pred = np.stack([(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1])  # crop px, centre-relative

        def change(r: np.ndarray) -> np.ndarray:
            return np.maximum(r, 1.0 / r)

        def sz(w: np.ndarray | float, h: np.ndarray | float) -> np.ndarray:
            pad = (w + h) * 0.5
            return np.sqrt((w + pad) * (h + pad))

        w_pred, h_pred = np.maximum(pred[2], 1e-6), np.maximum(pred[3], 1e-6)
        s_c = change(sz(w_pred, h_pred) / sz(self._size[0] * scale_z, self._size[1] * scale_z))
        r_c = change((self._size[0] / self._size[1]) / (w_pred / h_pred))
        penalty = np.exp(-(r_c * s_c - 1.0) * p.penalty_k)
        pscore = penalty * score
        if windowed:
            pscore = pscore * (1.0 - p.window_influence) + self._window * p.window_influence
        return _Search(center, score, margin, pred, penalty, int(np.argmax(pscore)))

    def _confidence(self, found: _Search) -> float:
        return float(min(max(found.margin[found.best], 0.0) / self._margin_ref, 1.0))

    def _commit(self, frame: np.ndarray, found: _Search, scale_z: float) -> TrackResult:
        p, best = self.params, found.best
        bbox = found.pred[:, best] / scale_z
        lr = float(found.penalty[best] * found.score[best] * p.lr)
        cx, cy = bbox[0] + found.center[0], bbox[1] + found.center[1]
        w = self._size[0] * (1 - lr) + bbox[2] * lr
        h = self._size[1] * (1 - lr) + bbox[3] * lr
        height_px, width_px = frame.shape[:2]
        cx, cy = min(max(cx, 0.0), width_px), min(max(cy, 0.0), height_px)
        w = min(max(w, p.min_size_px), width_px)
        h = min(max(h, p.min_size_px), height_px)
        self._center, self._size = np.array([cx, cy]), np.array([w, h])
        box = Box(float(cx - w / 2), float(cy - h / 2), float(w), float(h))
        return TrackResult(box, self._confidence(found), True)

    def _reacquire(self, frame: np.ndarray, track: TrackResult) -> TrackResult | None:
        """Search a grid of crops around the predicted position; move only to a verified candidate."""
        p = self.params
        good, predicted = self.loss.last_good_box, self.loss.predicted_box()
        if good is None or predicted is None or track.box is None:
            return None
        size = np.array([good.w, good.h], dtype=np.float64)
        pad = p.context_amount * float(np.sum(size))
        s_z = math.sqrt((size[0] + pad) * (size[1] + pad))
        scale_z, s_x = p.exemplar_size / s_z, s_z * p.instance_size / p.exemplar_size
        base = np.array(predicted.center)
        steps = (np.arange(p.reacquire_grid) - (p.reacquire_grid - 1) / 2.0) * 0.5 * s_x
        best = max(
            (self._search(frame, base + np.array([dx, dy]), s_x, scale_z, windowed=False)
             for dy in steps for dx in steps),
            key=self._confidence,
        )
        cx, cy = best.pred[:2, best.best] / scale_z + best.center
        candidate = Box(float(cx - size[0] / 2), float(cy - size[1] / 2), float(size[0]), float(size[1]))
        if not self.reacquirer.verify(frame, candidate, self._confidence(best), track.box, track.score,
                                      predicted, self.loss.frames_since_good, gap_frames=p.reacquire_every):
            return None
        self._center, self._size = np.array([cx, cy]), size
        self.reacquired += 1
        return TrackResult(candidate, self._confidence(best), True)


def make_nanotrack3(**params: Any) -> NanoTrack3:
    """NanoTrack v3 with usvdash's own Siamese pre/post-processing; params: NanoTrack3Params."""
    return NanoTrack3(build_params(NanoTrack3Params, params, "nanotrack3"))
