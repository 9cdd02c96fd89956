"""Sliding mode control of heading and surge, with a boundary layer against chattering.

Heading: error ``e = wrap(psi - psi_d)``, sliding surface ``s = (r - r_d) + lambda e``. The setpoint
has no rate, so ``r_d`` is the setpoint heading's rate, differentiated and low-passed:

    r_d += dt / (tau_rd + dt) (wrap(psi_d[k] - psi_d[k-1]) / dt - r_d),   |r_d| <= rd_max

(without it a pursuit on a curve, ``psi_d' = w``, keeps a lag ``e ~ -(w / lambda)(1 + phi lambda / k)``).
With the plant ``I r' = -D_r(r) + l T2 + delta`` and ``r_d' ~ 0``,

    s' = (-D_r(r) + l T2 + delta) / I + lambda (r - r_d)

and the law (equivalent control + switching term, ``sat`` instead of ``sgn``)

    T2 = ( D_r(r) - I lambda (r - r_d) - I k_psi sat(s / phi_psi) ) / l

gives ``s s' <= -(k_psi - |delta| / I) |s|`` outside the layer ``|s| <= phi_psi``: the surface is
reached when ``k_psi > |delta|_max / I``. Wind and waves on this boat give ``|delta| <~ 5 N m``
(REFERENCE.md 3), i.e. ``~0.4 rad/s^2``; the default ``k_psi`` has margin above that.

Surge: ``s_u = u - u_d``, ``T1 = D_u(u) - m k_u sat(s_u / phi_u)`` (first-order surface).
Inside the layers the law is a stiff linear one, so a constant disturbance leaves a small bias
``|s| <= phi |delta| / (I k)`` (no integral action, by design of the law).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from usvdash.control.base import BaseController, sat
from usvdash.types import Setpoint, VehicleState, Wrench, wrap_angle


@dataclass(frozen=True)
class SmcGains:
    """Surface slope, reaching gains (accelerations) and boundary-layer widths."""

    lambda_1_s: float = 1.0
    k_psi_rad_s2: float = 1.2
    phi_psi_rad_s: float = 0.25
    k_u_m_s2: float = 1.0
    phi_u_m_s: float = 0.3
    tau_rd_s: float = 0.5
    rd_max_rad_s: float = 0.5

    POSITIVE: ClassVar[tuple[str, ...]] = (
        "lambda_1_s", "k_psi_rad_s2", "phi_psi_rad_s", "k_u_m_s2", "phi_u_m_s", "tau_rd_s",
    )
    NON_NEGATIVE: ClassVar[tuple[str, ...]] = ("rd_max_rad_s",)


class SmcController(BaseController):
    """Sliding mode on heading (s = r - r_d + lambda e) and surge, boundary layer ``sat(s/phi)``."""

    name = "smc"
    gains_cls = SmcGains

    def reset(self) -> None:
        super().reset()
        self._psi_d_prev: float | None = None
        self._r_d = 0.0

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """The law is memoryless apart from ``r_d``: start it from the current yaw rate."""
        self._psi_d_prev = setpoint.psi_rad
        self._r_d = max(-self.gains.rd_max_rad_s, min(self.gains.rd_max_rad_s, state.r_rad_s))

    def _step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench:
        g, p = self.gains, self.plant
        r = state.r_rad_s
        if self._psi_d_prev is not None:
            rate = wrap_angle(setpoint.psi_rad - self._psi_d_prev) / dt_s
            self._r_d += dt_s / (g.tau_rd_s + dt_s) * (rate - self._r_d)
            self._r_d = max(-g.rd_max_rad_s, min(g.rd_max_rad_s, self._r_d))
        self._psi_d_prev = setpoint.psi_rad
        e_psi = wrap_angle(state.psi_rad - setpoint.psi_rad)
        s = (r - self._r_d) + g.lambda_1_s * e_psi
        t2 = (
            p.yaw_drag_n_m(r)
            - p.i_kg_m2 * g.lambda_1_s * (r - self._r_d)
            - p.i_kg_m2 * g.k_psi_rad_s2 * sat(s / g.phi_psi_rad_s)
        ) / p.arm_m
        s_u = state.u_m_s - setpoint.u_m_s
        t1 = p.surge_drag_n(state.u_m_s) - p.m_kg * g.k_u_m_s2 * sat(s_u / g.phi_u_m_s)
        return Wrench(t1, t2)
