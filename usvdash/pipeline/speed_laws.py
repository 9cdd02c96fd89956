"""Surge-speed laws: the paper's proportional law and a stand-off law that really holds distance.

``paper`` (the maritime benchmark paper), ``d`` the range and ``d*`` the stand-off:

    u = u_max d / d*   if d <= R_max,   else u_max          (clipped to [0, u_max])

It never gives zero speed at ``d = d*`` (at ``d = d*`` it asks for ``u_max``), so it cannot hold a
stand-off; it is kept for comparison. ``standoff`` (default, REFERENCE.md 4):

    u = clip(k (d - d*) + u_t, u_min, u_max) cos+(e_psi),   u_t = max(0, d' + u_own cos(bearing))

``u_t`` is the target's speed along the line of sight (range rate plus our own closing speed),
so in steady pursuit ``d -> d*`` with ``u -> u_t``; ``cos+(e) = max(cos e, 0)`` slows the boat
while it turns toward a target off the bow. Beyond ``R_max`` (or with no range yet): ``u_max``.
``u_min`` (-0.5 m/s by default) lets the boat back off when the target turns back toward it: in the
triangle in a storm this keeps the closest approach at 6.8 m instead of 5.0 m (stand-off 8 m).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from usvdash.config import GuidanceSettings
from usvdash.errors import UnknownNameError


@dataclass(frozen=True)
class SpeedInput:
    """What a law may use: range (None = unknown), range rate, own surge, bearing off the bow."""

    range_m: float | None
    range_rate_m_s: float | None
    u_own_m_s: float
    bearing_rad: float


def paper_speed(s: GuidanceSettings, x: SpeedInput) -> float:
    if x.range_m is None or x.range_m > s.range_max_m:
        return s.u_max_m_s
    return min(max(s.u_max_m_s * x.range_m / s.standoff_m, 0.0), s.u_max_m_s)


def standoff_speed(s: GuidanceSettings, x: SpeedInput) -> float:
    if x.range_m is None or x.range_m > s.range_max_m:
        u = s.u_max_m_s
    else:
        closing = x.u_own_m_s * math.cos(x.bearing_rad)
        u_target = max(0.0, (x.range_rate_m_s or 0.0) + closing)
        u = min(max(s.k_range_1_s * (x.range_m - s.standoff_m) + u_target, s.u_min_m_s), s.u_max_m_s)
    return u * max(math.cos(x.bearing_rad), 0.0)


SPEED_LAWS: dict[str, Callable[[GuidanceSettings, SpeedInput], float]] = {
    "standoff": standoff_speed,
    "paper": paper_speed,
}


def speed_law(name: str) -> Callable[[GuidanceSettings, SpeedInput], float]:
    if name not in SPEED_LAWS:
        raise UnknownNameError("speed law", name, SPEED_LAWS)
    return SPEED_LAWS[name]
