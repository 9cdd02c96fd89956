"""What happens on and in the camera: water droplets, splash blur and sensor noise.

Droplets stay put on the lens (seeded positions) and show a blurred, slightly brightened view
through them. Splashes arrive as a Poisson process (``splash_rate_hz``) and blur the whole frame
for 0.4 s. Pixel noise (sigma 0.007 of full scale, MBZIRC) comes from a pre-drawn bank of
signed noise read at a random offset per frame: drawing 1 M normals per frame would cost more
than the rest of the frame.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from usvdash.config import CameraSettings

SPLASH_S = 0.4


class Lens:
    def __init__(self, s: CameraSettings, width_px: int, height_px: int, rng: np.random.Generator) -> None:
        self.w, self.h, self.rng = width_px, height_px, rng
        self.splash_rate_hz = s.splash_rate_hz
        self.splash_until_s = -1.0
        self.last_t_s: float | None = None
        scale = width_px / 640.0
        self.droplets = [
            (int(rng.uniform(0, width_px)), int(rng.uniform(0, height_px)), max(3, int(rng.uniform(6, 22) * scale)))
            for _ in range(s.droplets)
        ]
        sigma = s.noise_sigma * 255.0
        self.pad = 16
        self.noise_pos: np.ndarray | None = None
        self.noise_neg: np.ndarray | None = None
        if sigma > 0:
            bank = rng.normal(0.0, sigma, (height_px + self.pad, width_px + self.pad, 3))
            bank = np.clip(np.round(bank), -60, 60)
            self.noise_pos = np.maximum(bank, 0).astype(np.uint8)
            self.noise_neg = np.maximum(-bank, 0).astype(np.uint8)

    def apply(self, img: np.ndarray, t_s: float) -> np.ndarray:
        dt = 0.0 if self.last_t_s is None else max(0.0, t_s - self.last_t_s)
        self.last_t_s = t_s
        if self.splash_rate_hz > 0 and dt > 0 and self.rng.random() < 1.0 - math.exp(-self.splash_rate_hz * dt):
            self.splash_until_s = t_s + SPLASH_S
        if t_s < self.splash_until_s:
            k = max(3, int(self.w / 60) | 1)
            img = cv2.stackBlur(img, (k, k))
            img = cv2.addWeighted(img, 0.85, np.full_like(img, 230), 0.15, 0.0)
        for x, y, r in self.droplets:
            self._droplet(img, x, y, r)
        if self.noise_pos is not None and self.noise_neg is not None:
            ox, oy = int(self.rng.integers(self.pad)), int(self.rng.integers(self.pad))
            cv2.add(img, self.noise_pos[oy : oy + self.h, ox : ox + self.w], dst=img)
            cv2.subtract(img, self.noise_neg[oy : oy + self.h, ox : ox + self.w], dst=img)
        return img

    def _droplet(self, img: np.ndarray, x: int, y: int, r: int) -> None:
        x0, y0, x1, y1 = max(0, x - r), max(0, y - r), min(self.w, x + r + 1), min(self.h, y + r + 1)
        if x1 <= x0 or y1 <= y0:
            return
        roi = img[y0:y1, x0:x1]
        # A drop is a small lens: flipped, blurred, a little brighter.
        kk = max(3, (r // 2) | 1)
        view = cv2.stackBlur(cv2.flip(roi, -1), (kk, kk))
        view = cv2.addWeighted(view, 0.9, np.full_like(view, 255), 0.1, 0.0)
        mask = np.zeros(roi.shape[:2], np.uint8)
        cv2.circle(mask, (x - x0, y - y0), r, 255, -1, cv2.LINE_AA)
        a = (mask.astype(np.float32) / 255.0)[..., None]
        roi[:] = (view * a + roi * (1.0 - a)).astype(np.uint8)
