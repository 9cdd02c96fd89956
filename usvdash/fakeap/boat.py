"""The fake autopilot's vehicle: modes, arming, guided targets and RC overrides -> thrust.

ArduPilot Rover behaviour it copies (the subset usvdash uses): motors only while armed; HOLD
stops them; GUIDED follows the newest velocity / yaw-rate target and stops when none came for
``GUIDED_TIMEOUT_S`` (3 s); MANUAL follows RC overrides (dropped after ``rc_override_time_s``,
3 s, ArduPilot's ``RC_OVERRIDE_TIME``). Its speed and turn-rate loops are a feed-forward of the
drag model plus a proportional term, the way Rover's ``ATC_SPEED_*`` / ``ATC_STR_RAT_*`` loops are
used: ``T_sum = d_u u* + d_uu |u*| u* + k_u M (u* - u)`` and ``T_diff l = d_r r* + d_rr |r*| r* +
k_r I (r* - r)``, ``T_L = (T_sum - T_diff) / 2``, ``T_R = (T_sum + T_diff) / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.config import VehicleSettings
from usvdash.mavlink.rover import GUIDED_TIMEOUT_S, MODES
from usvdash.types import Thrust, VehicleState

SUPPORTED_MODES = ("MANUAL", "HOLD", "GUIDED")


@dataclass
class Autopilot:
    """Mode, arming and the last commands, on the fake's wall clock (seconds)."""

    mode: str = "HOLD"
    armed: bool = False
    guided_u_m_s: float = 0.0
    guided_r_rad_s: float = 0.0
    guided_at_s: float = -math.inf
    rc_steer_us: int = 1500
    rc_throttle_us: int = 1500
    rc_at_s: float = -math.inf

    @property
    def custom_mode(self) -> int:
        return MODES[self.mode]


class BoatControl:
    """Thrust for the simulated boat from the autopilot's state.

    Args:
        vehicle: the boat (drag, inertia, thruster arm and limits).
        k_speed_1_s, k_rate_1_s: the speed and turn-rate loops' bandwidths.
        max_thrust_n: the thrust per side that full stick means (RC overrides).
        rc_override_time_s: overrides older than this are dropped.
    """

    def __init__(self, vehicle: VehicleSettings, *, k_speed_1_s: float = 2.0,
                 k_rate_1_s: float = 4.0, max_thrust_n: float = 50.0,
                 rc_override_time_s: float = 3.0) -> None:
        self.v = vehicle
        self.k_speed_1_s, self.k_rate_1_s = k_speed_1_s, k_rate_1_s
        self.max_thrust_n = max_thrust_n
        self.rc_override_time_s = rc_override_time_s

    def thrust(self, ap: Autopilot, usv: VehicleState, now_s: float) -> Thrust:
        if not ap.armed or ap.mode == "HOLD":
            return Thrust.zero()
        if ap.mode == "MANUAL":
            if now_s - ap.rc_at_s > self.rc_override_time_s:
                return Thrust.zero()
            throttle = (ap.rc_throttle_us - 1500) / 400.0
            steering = (ap.rc_steer_us - 1500) / 400.0
            return self._clip(self.max_thrust_n * (throttle + steering),
                              self.max_thrust_n * (throttle - steering))
        if now_s - ap.guided_at_s > GUIDED_TIMEOUT_S:
            return Thrust.zero()
        v = self.v
        u_c, r_c = ap.guided_u_m_s, ap.guided_r_rad_s
        mass = v.mass_kg + v.added_mass_surge_kg
        inertia = v.izz_kg_m2 + v.added_mass_yaw_kg_m2
        t_sum = (v.surge_drag_lin_n_s_m * u_c + v.surge_drag_quad_n_s2_m2 * abs(u_c) * u_c
                 + self.k_speed_1_s * mass * (u_c - usv.u_m_s))
        moment = (v.yaw_drag_lin_n_m_s * r_c + v.yaw_drag_quad_n_m_s2 * abs(r_c) * r_c
                  + self.k_rate_1_s * inertia * (r_c - usv.r_rad_s))
        t_diff = moment / v.thruster_arm_m
        return self._clip(0.5 * (t_sum - t_diff), 0.5 * (t_sum + t_diff))

    def _clip(self, left_n: float, right_n: float) -> Thrust:
        lo, hi = self.v.thrusters.min_n, self.v.thrusters.max_n
        return Thrust(min(max(left_n, lo), hi), min(max(right_n, lo), hi))
