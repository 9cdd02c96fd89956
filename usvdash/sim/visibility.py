"""Atmospheric attenuation: haze, fog and dust by the Koschmieder model.

    I = J t + A (1 - t),   t = exp(-beta d),   beta = 3.912 / visibility_m

``d`` is the range along the pixel's ray, ``J`` the scene colour and ``A`` the airlight. Dust
is yellow-brown and attenuates blue most (per-channel beta scale ~1.0/1.15/1.4 for R/G/B).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvdash.errors import ConfigError, check_choice

KOSCHMIEDER = 3.912  # -ln(0.02): 2 % contrast threshold


@dataclass(frozen=True)
class VisibilitySpec:
    """Default visibility, airlight colour (BGR) and per-channel beta scale (BGR)."""

    visibility_m: float
    airlight_bgr: tuple[int, int, int]
    beta_scale_bgr: tuple[float, float, float]
    description: str


VISIBILITIES: dict[str, VisibilitySpec] = {
    "clear": VisibilitySpec(20000.0, (235, 215, 200), (1.0, 1.0, 1.0), "clear air, 20 km"),
    "haze": VisibilitySpec(2000.0, (215, 205, 195), (1.1, 1.05, 1.0), "light haze, 2 km"),
    "fog": VisibilitySpec(300.0, (205, 205, 200), (1.0, 1.0, 1.0), "fog (levels 600/300/150 m)"),
    "dust": VisibilitySpec(200.0, (95, 150, 190), (1.4, 1.15, 1.0), "dust storm (1000/200/50 m)"),
}


def resolve(kind: str, visibility_m: float | None) -> tuple[VisibilitySpec, float]:
    """The spec of ``kind`` and the visibility to use; ConfigError on bad values."""
    check_choice("visibility", kind, VISIBILITIES)
    spec = VISIBILITIES[kind]
    if visibility_m is None:
        return spec, spec.visibility_m
    if not (math.isfinite(visibility_m) and 1.0 <= visibility_m <= 100_000.0):
        raise ConfigError(f"visibility_m must be in 1..100000 m, got {visibility_m!r}")
    return spec, float(visibility_m)


def betas_bgr(spec: VisibilitySpec, visibility_m: float) -> np.ndarray:
    """Extinction coefficients per channel (1/m), BGR order, shape (3,)."""
    return KOSCHMIEDER / visibility_m * np.asarray(spec.beta_scale_bgr, dtype=np.float32)


def transmission_bgr(spec: VisibilitySpec, visibility_m: float, range_m: float) -> np.ndarray:
    """``t = exp(-beta d)`` per channel for one range (the target's), shape (3,)."""
    return np.exp(-betas_bgr(spec, visibility_m) * np.float32(range_m))


def attenuate_colour(
    colour_bgr: np.ndarray, spec: VisibilitySpec, visibility_m: float, range_m: float
) -> np.ndarray:
    """Colour of a surface at ``range_m`` after haze: ``J t + A (1 - t)``."""
    t = transmission_bgr(spec, visibility_m, range_m)
    a = np.asarray(spec.airlight_bgr, dtype=np.float32)
    return np.asarray(colour_bgr, dtype=np.float32) * t + a * (1.0 - t)
