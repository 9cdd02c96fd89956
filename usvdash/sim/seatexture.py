"""A periodic wave-chop texture with pre-blurred levels (a mip chain) for the sea surface.

Band-passed noise (wavelengths ~0.5-8 m, crests across the wave direction) made in the Fourier
domain, so the tile wraps seamlessly; level ``L`` is the same spectrum times the transform of a
Gaussian of sigma ``2^L / 2`` texels, so distant rows (large pixel footprints) do not alias.
"""

from __future__ import annotations

import math

import numpy as np


class MipTexture:
    """``levels_data[L]``: float32 (size, size) tiles, rows = world y, columns = world x."""

    def __init__(self, rng: np.random.Generator, direction_rad: float, size: int = 256,
                 texel_m: float = 0.125, levels: int = 7) -> None:
        self.size, self.texel_m, self.levels, self.direction_rad = size, texel_m, levels, direction_rad
        f = np.fft.fftfreq(size)  # cycles per texel
        fx, fy = np.meshgrid(f, f)  # columns = x, rows = y
        fm = np.hypot(fx, fy) / texel_m  # cycles per metre
        theta = np.arctan2(fy, fx)
        with np.errstate(divide="ignore"):
            amp = np.where(fm > 0, fm ** -1.1, 0.0)
        amp *= np.exp(-((fm / 1.8) ** 2)) * (1.0 - np.exp(-((fm / 0.15) ** 2)))
        amp *= 0.25 + 0.75 * np.cos(theta - direction_rad) ** 2
        noise = np.fft.fft2(rng.standard_normal((size, size)))
        spec = noise * amp
        base = np.real(np.fft.ifft2(spec))
        scale = 1.0 / (base.std() + 1e-12)
        f_texel2 = fx * fx + fy * fy
        self.levels_data: list[np.ndarray] = []
        for lvl in range(levels):
            sigma = 0.5 * 2.0**lvl
            blur = np.exp(-2.0 * math.pi**2 * sigma**2 * f_texel2)
            self.levels_data.append((np.real(np.fft.ifft2(spec * blur)) * scale).astype(np.float32))
