"""Sliding mode control of heading and surge, with a boundary layer against chattering.

Heading: error ``e = wrap(psi - psi_d)``, sliding surface ``s = r + lambda e`` (``r_d = 0``: the
camera gives no heading-rate reference). With the plant ``I r' = -D_r(r) + l T2 + delta``,

    s' = r' + lambda r = (-D_r(r) + l T2 + delta) / I + lambda r

and the law (equivalent control + switching term, ``sat`` instead of ``sgn``)

    T2 = ( D_r(r) - I lambda r - I k_psi sat(s / phi_psi) ) / l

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

    POSITIVE: ClassVar[tuple[str, ...]] = (
        "lambda_1_s", "k_psi_rad_s2", "phi_psi_rad_s", "k_u_m_s2", "phi_u_m_s",
    )


class SmcController(BaseController):
    """Sliding mode on heading (s = r + lambda e) and surge, boundary layer ``sat(s/phi)``."""

    name = "smc"
    gains_cls = SmcGains

    def _step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench:
        g, p = self.gains, self.plant
        r = state.r_rad_s
        e_psi = wrap_angle(state.psi_rad - setpoint.psi_rad)
        s = r + g.lambda_1_s * e_psi
        t2 = (
            p.yaw_drag_n_m(r)
            - p.i_kg_m2 * g.lambda_1_s * r
            - p.i_kg_m2 * g.k_psi_rad_s2 * sat(s / g.phi_psi_rad_s)
        ) / p.arm_m
        s_u = state.u_m_s - setpoint.u_m_s
        t1 = p.surge_drag_n(state.u_m_s) - p.m_kg * g.k_u_m_s2 * sat(s_u / g.phi_u_m_s)
        return Wrench(t1, t2)
