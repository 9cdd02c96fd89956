"""Wrench (T1 surge, T2 yaw) to per-side thrust with limits, keeping yaw authority first.

Unconstrained allocation (Wrench convention, ``usvdash.types``):

    T_L = T1/2 - T2/2,    T_R = T1/2 + T2/2

With each side in ``[min_n, max_n]`` the reachable set is a diamond. Yaw first means: clip T2 to
``|T2| <= max_n - min_n``, then clip T1 to what is left for that T2,

    2 min_n + |T2| <= T1 <= 2 max_n - |T2|

so a boat asked for full speed still turns (the surge demand gives way, not the heading).

But yaw never drives the boat the other way than asked. With limits that are not symmetric
(-25..+50 N) full yaw forces ``T1 = 2 min_n + (max_n - min_n) = +25 N``: a boat asked to back
off while turning hard gathered way forward instead (backing away from a boat that turned
towards us, it drove into it). So ``|T2|`` is also capped where the floor of ``T1`` would rise
above ``max(T1_demand, 0)`` (and its ceiling fall below ``min(T1_demand, 0)``):

    |T2| <= max(T1, 0) - 2 min_n,     |T2| <= 2 max_n - min(T1, 0)

continuous in the demand: backing with full yaw gives ``T1 = 0`` (a turn on the spot), a small
forward demand gets exactly what it asked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.config import ThrusterSettings
from usvdash.errors import ConfigError
from usvdash.types import Thrust, Wrench


@dataclass(frozen=True)
class MixResult:
    """The thrust sent, the wrench it really produces, and whether any limit was hit."""

    thrust: Thrust
    achieved: Wrench
    saturated: bool


class Mixer:
    """Per-side thrust limits with yaw priority. ``mix`` never returns NaN."""

    def __init__(self, min_n: float = -25.0, max_n: float = 50.0) -> None:
        if not (math.isfinite(min_n) and math.isfinite(max_n)):
            raise ConfigError(f"mixer limits must be finite, got min_n={min_n}, max_n={max_n}")
        if min_n > 0:
            raise ConfigError(f"mixer min_n must be <= 0, got {min_n}")
        if max_n <= 0:
            raise ConfigError(f"mixer max_n must be > 0, got {max_n}")
        self.min_n = float(min_n)
        self.max_n = float(max_n)
        self.t2_max_n = self.max_n - self.min_n

    @classmethod
    def from_settings(cls, thrusters: ThrusterSettings) -> Mixer:
        return cls(min_n=thrusters.min_n, max_n=thrusters.max_n)

    def mix(self, wrench: Wrench) -> Thrust:
        """``Thrust(left_n, right_n)`` within limits; a non-finite wrench gives zero thrust."""
        left, right, _ = self.sides(wrench.t1_n, wrench.t2_n)
        return Thrust(left, right)

    def mix_info(self, wrench: Wrench) -> MixResult:
        left, right, saturated = self.sides(wrench.t1_n, wrench.t2_n)
        return MixResult(Thrust(left, right), Wrench(left + right, right - left), saturated)

    def sides(self, t1: float, t2: float) -> tuple[float, float, bool]:
        """``(left_n, right_n, saturated)`` for a demand, in plain floats (the fast path)."""
        if not (math.isfinite(t1) and math.isfinite(t2)):
            return 0.0, 0.0, True
        t2m = self.t2_max_n
        floor_cap = (t1 if t1 > 0.0 else 0.0) - 2.0 * self.min_n
        ceiling_cap = 2.0 * self.max_n - (t1 if t1 < 0.0 else 0.0)
        if floor_cap < t2m:
            t2m = floor_cap
        if ceiling_cap < t2m:
            t2m = ceiling_cap
        t2c = -t2m if t2 < -t2m else (t2m if t2 > t2m else t2)
        a = t2c if t2c >= 0 else -t2c
        lo = 2.0 * self.min_n + a
        hi = 2.0 * self.max_n - a
        t1c = lo if t1 < lo else (hi if t1 > hi else t1)
        lo_n, hi_n = self.min_n, self.max_n
        left = 0.5 * (t1c - t2c)
        right = 0.5 * (t1c + t2c)
        left = lo_n if left < lo_n else (hi_n if left > hi_n else left)
        right = lo_n if right < lo_n else (hi_n if right > hi_n else right)
        return left, right, (t1c != t1 or t2c != t2)

    def achievable(self, t1: float, t2: float) -> tuple[float, float]:
        """The ``(T1, T2)`` the thrusters can really give for this demand (for anti-windup)."""
        left, right, _ = self.sides(t1, t2)
        return left + right, right - left
