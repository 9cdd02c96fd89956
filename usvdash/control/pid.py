"""PID heading + PI surge, with derivative on the measured yaw rate, a filter and anti-windup.

Heading (``e_psi = wrap(psi_d - psi)``, wrapped to (-pi, pi] before it is used):

    r_f[k]  = r_f[k-1] + dt / (tau_d + dt) (r[k] - r_f[k-1])         first-order filter on the gyro
    T2      = kp_psi e_psi + I_psi - kd_psi r_f                        derivative on measurement: no kick
    I_psi  += ki_psi e_psi dt   only while |e_psi| <= i_zone_psi_rad, and not while T2 saturates in
                                the direction e_psi pushes; |I_psi| <= i_psi_max_n

Surge (``e_u = u_d - u``), with the still-water drag as feed-forward:

    T1      = ff (d_u1 u_d + d_u2 |u_d| u_d) + kp_u e_u + I_u,   I_u += ki_u e_u dt (same rules,
                                                                    zone |e_u| <= i_zone_u_m_s)

Anti-windup is conditional integration against the mixer's real limits (yaw first), so the
integrators never charge up while the thrusters cannot follow; the integration zone (integral
separation) keeps a large turn from charging an integral that would then overshoot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from usvdash.control.base import BaseController
from usvdash.types import Setpoint, VehicleState, Wrench, wrap_angle


@dataclass(frozen=True)
class PidGains:
    """Gains in newtons of thrust per unit of error (T2 for heading, T1 for surge)."""

    kp_psi_n_rad: float = 60.0
    ki_psi_n_rad_s: float = 15.0
    kd_psi_n_s_rad: float = 45.0
    tau_d_s: float = 0.05
    i_psi_max_n: float = 25.0
    kp_u_n_s_m: float = 60.0
    ki_u_n_m: float = 25.0
    i_u_max_n: float = 40.0
    i_zone_psi_rad: float = 0.2
    i_zone_u_m_s: float = 0.3
    feedforward: float = 1.0

    NON_NEGATIVE: ClassVar[tuple[str, ...]] = (
        "kp_psi_n_rad", "ki_psi_n_rad_s", "kd_psi_n_s_rad", "tau_d_s", "i_psi_max_n",
        "kp_u_n_s_m", "ki_u_n_m", "i_u_max_n", "feedforward", "i_zone_psi_rad", "i_zone_u_m_s",
    )


class PidController(BaseController):
    """PID on heading (derivative from the gyro, filtered) and PI on surge, with anti-windup."""

    name = "pid"
    gains_cls = PidGains

    def reset(self) -> None:
        super().reset()
        self._i_psi = 0.0
        self._i_u = 0.0
        self._r_f: float | None = None

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """Set the integrators so the first output equals ``wrench`` (within their limits)."""
        g = self.gains
        e_psi = wrap_angle(setpoint.psi_rad - state.psi_rad)
        self._r_f = state.r_rad_s
        p2 = g.kp_psi_n_rad * e_psi - g.kd_psi_n_s_rad * state.r_rad_s
        p1 = g.feedforward * self.plant.surge_drag_n(setpoint.u_m_s) + g.kp_u_n_s_m * (
            setpoint.u_m_s - state.u_m_s
        )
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
        p2 = g.kp_psi_n_rad * e_psi - g.kd_psi_n_s_rad * self._r_f
        p1 = g.feedforward * self.plant.surge_drag_n(setpoint.u_m_s) + g.kp_u_n_s_m * e_u
        d1, d2 = p1 + self._i_u, p2 + self._i_psi
        got1, got2 = self.mixer.achievable(d1, d2)
        # Conditional integration: freeze a channel whose demand is clipped in the error's direction.
        if abs(e_psi) <= g.i_zone_psi_rad and not (
            d2 != got2 and e_psi * (d2 - got2) > 0
        ):
            self._i_psi = _clip(self._i_psi + g.ki_psi_n_rad_s * e_psi * dt_s, g.i_psi_max_n)
        if abs(e_u) <= g.i_zone_u_m_s and not (
            d1 != got1 and e_u * (d1 - got1) > 0
        ):
            self._i_u = _clip(self._i_u + g.ki_u_n_m * e_u * dt_s, g.i_u_max_n)
        return Wrench(p1 + self._i_u, p2 + self._i_psi)


def _clip(x: float, limit: float) -> float:
    return -limit if x < -limit else (limit if x > limit else x)


