"""The identification manoeuvres, open loop on the thrusters, bounded in time and thrust:

- speed step: ``T2 = 0`` and ``T1`` at 25%, 70%, then 45% of full forward thrust, 20 s each;
- zig-zag 10/10: 15 s straight at the cruise thrust (from the speed step's fit), then
  ``T2 = +-delta`` (half of ``max_n``, within the limits), reversed each time the heading passes
  +-10 deg from the initial heading, for 60 s;
- gentle zig-zag: the same at ``T2 = +-max_n / 10``, reversed at +-5 deg (``identify_in_sim``):
  turns slow enough that the linear yaw damping, not the ``|r| r`` drag, holds the rate.

All run in the simulator through the world backend (``usvdash.trials.manoeuvre.open_loop``);
the series they return are what ``usvdash.identify.fit`` fits (and what a telemetry log gives).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from usvdash.config import Settings
from usvdash.trials.manoeuvre import open_loop
from usvdash.types import Thrust, wrap_angle

ZIGZAG_DEG = 10.0
DELTA_FRAC = 0.5


def speed_step(settings: Settings, *, seed: int = 0, leg_s: float = 20.0) -> dict[str, np.ndarray]:
    full = 2.0 * settings.vehicle.thrusters.max_n
    levels = (0.25, 0.7, 0.45)

    def thrust(t_s: float, nav: Any) -> Thrust:
        side = 0.5 * full * levels[min(int(t_s // leg_s), len(levels) - 1)]
        return Thrust(side, side)

    return open_loop(settings, thrust, leg_s * len(levels), seed=seed)


def zigzag(settings: Settings, *, seed: int = 0, approach_s: float = 15.0,
           duration_s: float = 60.0, t1_n: float | None = None,
           delta_frac: float | None = None, bound_deg: float | None = None) -> dict[str, np.ndarray]:
    """``t1_n``: the total thrust (default ``max_n``; ``identify_in_sim`` gives the cruise drag
    from the speed step's fit, so K and T are found at the cruise speed). ``delta_frac``: ``T2``
    as a share of ``max_n`` (default ``DELTA_FRAC``); ``bound_deg``: the heading that reverses it
    (default ``ZIGZAG_DEG``)."""
    lim = settings.vehicle.thrusters
    t1 = lim.max_n if t1_n is None else min(max(t1_n, 0.2 * lim.max_n), 1.6 * lim.max_n)
    delta_frac = DELTA_FRAC if delta_frac is None else delta_frac
    delta = min(delta_frac * lim.max_n, 2.0 * lim.max_n - t1, t1 - 2.0 * lim.min_n)
    psi0: list[float] = []
    sign = [1.0]
    bound = math.radians(ZIGZAG_DEG if bound_deg is None else bound_deg)

    def thrust(t_s: float, nav: Any) -> Thrust:
        if t_s < approach_s:
            return Thrust(0.5 * t1, 0.5 * t1)
        if not psi0:
            psi0.append(nav.psi_rad)
        dpsi = wrap_angle(nav.psi_rad - psi0[0])
        if sign[0] > 0 and dpsi >= bound:
            sign[0] = -1.0
        elif sign[0] < 0 and dpsi <= -bound:
            sign[0] = 1.0
        t2 = sign[0] * delta
        return Thrust(0.5 * (t1 - t2), 0.5 * (t1 + t2))

    return open_loop(settings, thrust, approach_s + duration_s, seed=seed)
