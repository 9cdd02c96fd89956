"""Training pairs as in GOT-10k-style Siamese training: a template crop and a search crop of one target.

For pair ``(epoch, index)`` (its own random stream, so a pair is the same whoever draws it, and a
resumed run draws the same pairs): a sequence uniformly, a template frame with the target visible,
a search frame at most ``max_gap_frames`` away with the target visible. Crops follow SiamFC:
context ``p = context (w + h)``, template side ``s_z = sqrt((w + p)(h + p))`` resized to
``exemplar_px``, search side ``s_x = s_z instance_px / exemplar_px`` resized to ``instance_px``,
padded with the frame's mean colour. Jitter: the search side is scaled by ``exp(U(-a, a))``
(``a = scale_jitter``) and stretched per axis by ``exp(U(-stretch, stretch))``, its centre moved by up to
``shift_px`` crop pixels (the target moves the other way; ``box_x`` says where it is); the template
gets the same with ``template_jitter``. Appearance: colour jitter (per-channel gain, brightness),
gray-scale (both crops), Gaussian blur (search crop). Crops are BGR uint8.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from usvdash.bench.datasets import Sequence
from usvdash.errors import ConfigError


@dataclass(frozen=True)
class PairConfig:
    """Crop geometry and augmentation of training pairs (crop sizes in pixels of the crop)."""

    exemplar_px: int = 127
    instance_px: int = 255
    context: float = 0.5
    max_gap_frames: int = 100
    scale_jitter: float = 0.15
    """Search side scaled by exp(U(-a, a)): the target's size in the crop varies by that much."""
    stretch: float = 0.05
    """Per-axis aspect jitter, exp(U(-s, s)), on both crops."""
    shift_px: float = 24.0
    """Search-crop centre moved by up to this many crop pixels per axis (target off-centre)."""
    template_jitter: float = 0.03
    """Template side jitter (log) and centre shift (fraction of exemplar_px)."""
    color_prob: float = 0.8
    color_gain: float = 0.15
    gray_prob: float = 0.15
    blur_prob: float = 0.2
    blur_sigma_px: tuple[float, float] = (0.5, 1.8)
    min_size_px: float = 2.0
    """Frames whose box is smaller than this (either side) are not drawn."""

    def __post_init__(self) -> None:
        if not (0 < self.exemplar_px <= self.instance_px):
            raise ConfigError(f"exemplar_px and instance_px must satisfy 0 < exemplar_px <= instance_px, "
                              f"got {self.exemplar_px}, {self.instance_px}")
        if self.max_gap_frames < 0:
            raise ConfigError(f"max_gap_frames must be >= 0, got {self.max_gap_frames}")
        for name in ("scale_jitter", "stretch", "shift_px", "template_jitter", "color_gain"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("color_prob", "gray_prob", "blur_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must be in [0, 1], got {getattr(self, name)}")


@dataclass(frozen=True)
class Pair:
    """One training pair: BGR uint8 crops and the target box ``(cx, cy, w, h)`` in each crop's pixels."""

    z: np.ndarray
    x: np.ndarray
    box_z: np.ndarray
    box_x: np.ndarray
    sequence: str
    frames: tuple[int, int]


def context_side(w: float, h: float, context: float) -> float:
    """SiamFC's template side: ``sqrt((w + p)(h + p))`` with ``p = context (w + h)``."""
    pad = context * (w + h)
    return math.sqrt((w + pad) * (h + pad))


def crop_patch(image: np.ndarray, center: tuple[float, float], side_px: tuple[float, float], out_px: int,
               fill: tuple[float, float, float]) -> np.ndarray:
    """The ``side_px`` (x, y) rectangle centred on ``center``, resized to ``out_px`` square, BGR uint8.

    Same mapping as the runtime trackers' crops: output pixel ``u`` samples
    ``x = cx + (u - (out_px - 1) / 2) side / out_px``; outside the frame: ``fill``.
    """
    kx, ky = side_px[0] / out_px, side_px[1] / out_px
    half = (out_px - 1) / 2.0
    m = np.array([[kx, 0.0, center[0] - half * kx], [0.0, ky, center[1] - half * ky]])
    return cv2.warpAffine(image, m, (out_px, out_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=fill)


def valid_frames(seq: Sequence, min_size_px: float) -> np.ndarray:
    """Indices of frames whose target is visible with a box of at least ``min_size_px``."""
    ok = (seq.gt[:, 2] >= min_size_px) & (seq.gt[:, 3] >= min_size_px)
    if seq.visible is not None:
        ok &= seq.visible
    return np.flatnonzero(ok)


class PairSampler:
    """Draws reproducible training pairs from sequences (see the module docstring)."""

    def __init__(self, sequences: list[Sequence], config: PairConfig | None = None, seed: int = 0) -> None:
        self.config = cfg = config or PairConfig()
        self.seed = seed
        self._seqs: list[tuple[Sequence, np.ndarray]] = []
        for seq in sequences:
            frames = valid_frames(seq, cfg.min_size_px)
            if len(frames) >= 1:
                self._seqs.append((seq, frames))
        if not self._seqs:
            raise ConfigError("no sequence has a frame with a visible target to train on")

    @property
    def sequences(self) -> list[str]:
        return [s.name for s, _ in self._seqs]

    def pair(self, epoch: int, index: int) -> Pair:
        """Pair ``index`` of ``epoch``: the same numbers give the same pair."""
        rng = np.random.default_rng([self.seed, epoch, index])
        seq, frames = self._seqs[int(rng.integers(len(self._seqs)))]
        i_z = int(frames[rng.integers(len(frames))])
        gap = self.config.max_gap_frames
        near = frames[(frames >= i_z - gap) & (frames <= i_z + gap)]
        i_x = int(near[rng.integers(len(near))])
        img_z = _read(seq.frames[i_z])
        img_x = img_z if i_x == i_z else _read(seq.frames[i_x])
        z, box_z = self._crop(rng, img_z, seq.gt[i_z], search=False)
        x, box_x = self._crop(rng, img_x, seq.gt[i_x], search=True)
        z, x = self._appearance(rng, z, x)
        return Pair(z, x, box_z, box_x, seq.name, (i_z, i_x))

    def _crop(self, rng: np.random.Generator, image: np.ndarray, gt: np.ndarray, *, search: bool
              ) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        x, y, w, h = (float(v) for v in gt)
        cx, cy = x + w / 2.0, y + h / 2.0
        side = context_side(w, h, cfg.context)
        out = cfg.instance_px if search else cfg.exemplar_px
        if search:
            side *= cfg.instance_px / cfg.exemplar_px
            scale = math.exp(rng.uniform(-cfg.scale_jitter, cfg.scale_jitter))
            shift = rng.uniform(-cfg.shift_px, cfg.shift_px, size=2)
        else:
            scale = math.exp(rng.uniform(-cfg.template_jitter, cfg.template_jitter))
            shift = rng.uniform(-1.0, 1.0, size=2) * cfg.template_jitter * out
        stretch = np.exp(rng.uniform(-cfg.stretch, cfg.stretch, size=2))
        sides = (side * scale * stretch[0], side * scale * stretch[1])
        k = np.array(sides) / out
        center = (cx + shift[0] * k[0], cy + shift[1] * k[1])
        fill = tuple(float(v) for v in image.reshape(-1, 3).mean(axis=0))
        patch = crop_patch(image, center, sides, out, fill)  # type: ignore[arg-type]
        half = (out - 1) / 2.0
        box = np.array([(cx - center[0]) / k[0] + half, (cy - center[1]) / k[1] + half, w / k[0], h / k[1]])
        return patch, box

    def _appearance(self, rng: np.random.Generator, z: np.ndarray, x: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        out = []
        for patch in (z, x):
            if rng.random() < cfg.color_prob:
                gain = 1.0 + rng.uniform(-cfg.color_gain, cfg.color_gain, size=3)
                offset = rng.uniform(-cfg.color_gain, cfg.color_gain) * 255.0
                patch = np.clip(patch.astype(np.float32) * gain + offset, 0, 255).astype(np.uint8)
            out.append(patch)
        z, x = out
        if rng.random() < cfg.gray_prob:
            z, x = (cv2.cvtColor(cv2.cvtColor(p, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR) for p in (z, x))
        if rng.random() < cfg.blur_prob:
            sigma = rng.uniform(*cfg.blur_sigma_px)
            x = cv2.GaussianBlur(x, (0, 0), sigma)
        return np.ascontiguousarray(z), np.ascontiguousarray(x)


def _read(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise OSError(f"cannot read frame {path}")
    return image
