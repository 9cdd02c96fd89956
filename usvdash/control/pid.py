"""PID heading + PI surge, with derivative on the measured yaw rate, a filter and anti-windup.

Heading (``e_psi = wrap(psi_d - psi)``, wrapped to (-pi, pi] before it is used):

    r_f[k]  = r_f[k-1] + dt / (tau_d + dt) (r[k] - r_f[k-1])         first-order filter on the gyro
    T2      = kp_psi e_psi + I_psi - kd_psi r_f                        derivative on measurement
              + quad_yaw_ff d_r2 |r_f| r_f / l                         quadratic yaw drag (off by default)
              + rd_ff (kd_psi + D) r_d                                 a turn at the setpoint's rate r_d
    I_psi  += ki_psi e_psi dt   not while T2 saturates in the direction e_psi pushes, nor while
                                the error decays by itself, e e' < -e^2 / i_hold_tau_s, with
                                e' = r_d - r_f (r_d the setpoint's rate, filtered with tau_rd_s);
                                |I_psi| <= i_psi_max_n

Surge (``e_u = u_d - u``), with the drag at the speed through the water as feed-forward:

    T1      = ff D_u(u_d - (u - u_w)) + kp_u e_u + I_u,   I_u += ki_u e_u dt (same rule)

(``u_w`` the surge through the water when the navigation gives it, else ``u_w = u``.)
Anti-windup is conditional integration against the mixer's real limits (yaw first), so the
integrators never charge up while the thrusters cannot follow. An optional integration zone
(``i_zone_*``, off by default) also stops them outside a band around the setpoint.

Default gains come from the vehicle by pole placement on the first-order Nomoto model
(``usvdash.control.design.pid_defaults``; the dataclass defaults are the reference boat's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from usvdash.config import ThrusterSettings, VehicleSettings
from usvdash.control.base import BaseController, SetpointRate, decaying
from usvdash.control.design import pid_defaults
from usvdash.types import Setpoint, VehicleState, Wrench, wrap_angle


@dataclass(frozen=True)
class PidGains:
    """Gains in newtons of thrust per unit of error (T2 for heading, T1 for surge)."""

    kp_psi_n_rad: float = 174.0
    ki_psi_n_rad_s: float = 81.2
    kd_psi_n_s_rad: float = 102.8
    tau_d_s: float = 0.05
    i_psi_max_n: float = 37.5
    kp_u_n_s_m: float = 50.5
    ki_u_n_m: float = 42.0
    i_u_max_n: float = 40.0
    i_zone_psi_rad: float = math.inf
    i_zone_u_m_s: float = math.inf
    feedforward: float = 1.0
    i_hold_tau_s: float = 4.29
    tau_rd_s: float = 0.5
    rd_max_rad_s: float = 0.5
    rd_ff: float = 1.0
    quad_yaw_ff: float = 0.0
    psi_filter_rad_s: float = 0.2
    """Heading filter bandwidth (``usvdash.control.heading_filter``; 0: raw readings)."""

    POSITIVE: ClassVar[tuple[str, ...]] = ("i_hold_tau_s", "tau_rd_s")
    NON_NEGATIVE: ClassVar[tuple[str, ...]] = (
        "psi_filter_rad_s",
        "kp_psi_n_rad", "ki_psi_n_rad_s", "kd_psi_n_s_rad", "tau_d_s", "i_psi_max_n",
        "kp_u_n_s_m", "ki_u_n_m", "i_u_max_n", "feedforward", "i_zone_psi_rad", "i_zone_u_m_s",
        "rd_ff", "rd_max_rad_s", "quad_yaw_ff",
    )


class PidController(BaseController):
    """PID on heading (derivative from the gyro, filtered) and PI on surge, with anti-windup."""

    name = "pid"
    gains_cls = PidGains

    @staticmethod
    def derive(vehicle: VehicleSettings, thrusters: ThrusterSettings) -> dict[str, float]:
        return pid_defaults(vehicle, thrusters)

    def reset(self) -> None:
        super().reset()
        self._i_psi = 0.0
        self._i_u = 0.0
        self._r_f: float | None = None
        self._rate = SetpointRate(self.gains.tau_rd_s, self.gains.rd_max_rad_s)

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """Set the integrators so the first output equals ``wrench`` (within their limits)."""
        g = self.gains
        e_psi = wrap_angle(setpoint.psi_rad - state.psi_rad)
        self._r_f = state.r_rad_s
        self._rate.reset(state.r_rad_s, setpoint.psi_rad)
        p2 = (g.kp_psi_n_rad * e_psi - g.kd_psi_n_s_rad * state.r_rad_s
              + g.quad_yaw_ff * self._quad_yaw_n(state.r_rad_s)
              + g.rd_ff * self._turn_n(self._rate.r_d_rad_s))
        ff = self.plant.surge_drag_n(self.plant.feedforward_speed_m_s(state, setpoint.u_m_s))
        p1 = g.feedforward * ff + g.kp_u_n_s_m * (setpoint.u_m_s - state.u_m_s)
        self._i_psi = _clip(wrench.t2_n - p2, g.i_psi_max_n)
        self._i_u = _clip(wrench.t1_n - p1, g.i_u_max_n)

    def _step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench:
        g = self.gains
        e_psi = wrap_angle(setpoint.psi_rad - state.psi_rad)
        e_u = setpoint.u_m_s - state.u_m_s
        if self._r_f is None:
            self._r_f = state.r_rad_s
        else:
            self._r_f += dt_s / (g.tau_d_s + dt_s) * (state.r_rad_s - self._r_f)
        r_d = self._rate.update(setpoint.psi_rad, dt_s)
        p2 = (g.kp_psi_n_rad * e_psi - g.kd_psi_n_s_rad * self._r_f
              + g.quad_yaw_ff * self._quad_yaw_n(self._r_f) + g.rd_ff * self._turn_n(r_d))
        ff = self.plant.surge_drag_n(self.plant.feedforward_speed_m_s(state, setpoint.u_m_s))
        p1 = g.feedforward * ff + g.kp_u_n_s_m * e_u
        d1, d2 = p1 + self._i_u, p2 + self._i_psi
        got1, got2 = self.mixer.achievable(d1, d2)
        # Conditional integration: freeze a channel whose demand is clipped in the error's direction.
        if abs(e_psi) <= g.i_zone_psi_rad and not (
            (d2 != got2 and e_psi * (d2 - got2) > 0) or decaying(e_psi, r_d - self._r_f, g.i_hold_tau_s)
        ):
            self._i_psi = _clip(self._i_psi + g.ki_psi_n_rad_s * e_psi * dt_s, g.i_psi_max_n)
        if abs(e_u) <= g.i_zone_u_m_s and not (
            d1 != got1 and e_u * (d1 - got1) > 0
        ):
            self._i_u = _clip(self._i_u + g.ki_u_n_m * e_u * dt_s, g.i_u_max_n)
        return Wrench(p1 + self._i_u, p2 + self._i_psi)

    def _turn_n(self, r_d: float) -> float:
        """``(kd + D) r_d``: derivative on ``r_d - r`` and the linear yaw drag of a steady turn."""
        return (self.gains.kd_psi_n_s_rad + self.plant.d_r1_eff / self.plant.arm_m) * r_d

    def _quad_yaw_n(self, r: float) -> float:
        p = self.plant
        return p.d_r2 * abs(r) * r / p.arm_m


def _clip(x: float, limit: float) -> float:
    return -limit if x < -limit else (limit if x > limit else x)


