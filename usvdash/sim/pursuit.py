"""A built-in pursuit on the simulator's truth, so ``usvdash sim`` and ``dataset synth`` move.

Not a controller for trials (those live in usvdash.control); just enough to keep the target
ahead. Heading toward the target, speed that holds a stand-off distance:

    psi_d = atan2(y_t - y, x_t - x),   u_d = clip(k_d (d - d_0) + u_t, 0, u_max)
    T1 = drag(u_d) + k_u (u_d - u),    T2 = (k_psi wrap(psi_d - psi) - k_r r) / l
    T_L = T1/2 - T2/2,   T_R = T1/2 + T2/2
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.sim.dynamics import HullParams
from usvdash.types import TargetState, Thrust, VehicleState, wrap_angle


@dataclass(frozen=True)
class PursuitGains:
    standoff_m: float = 8.0
    k_range_1_s: float = 0.3
    u_max_m_s: float = 2.0
    k_u_n_s_m: float = 40.0
    k_psi_n_m: float = 12.0
    k_r_n_m_s: float = 6.0


def pursuit(usv: VehicleState, target: TargetState, hull: HullParams,
            gains: PursuitGains = PursuitGains()) -> Thrust:
    """Per-side thrust commands (before the thrusters' limits) chasing ``target``."""
    dx, dy = target.x_m - usv.x_m, target.y_m - usv.y_m
    d = math.hypot(dx, dy)
    psi_d = math.atan2(dy, dx)
    u_d = min(gains.u_max_m_s, max(0.0, gains.k_range_1_s * (d - gains.standoff_m) + target.u_m_s))
    t1 = hull.surge_drag_n(u_d) + gains.k_u_n_s_m * (u_d - usv.u_m_s)
    t2 = (gains.k_psi_n_m * wrap_angle(psi_d - usv.psi_rad) - gains.k_r_n_m_s * usv.r_rad_s) / hull.arm_m
    return Thrust(0.5 * t1 - 0.5 * t2, 0.5 * t1 + 0.5 * t2)
