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

Inside the layer the law alone is a stiff linear one, ``s' = -(k / phi) s + delta / I``, so a
constant disturbance (a thrust mismatch, wind) would leave a bias ``s = phi delta / (I k)``. An
integral of the surface removes it (conditional integration, after Seshagiri & Khalil 2005,
"Robust output feedback regulation of minimum-phase nonlinear systems using conditional
integrators", Automatica 41):

    T2 += -I ki_psi w,   w' = s               inside the layer (|s| < phi_psi)
                         w' = phi sat(s / phi)  outside it while |lambda e| < phi_psi
                         w' = 0                 outside it while |lambda e| >= phi_psi
    and w' = 0 while the mixer clips T2 in the direction that would charge w further

so in the layer ``s'' + (k / phi) s' + ki s = 0``: with ``ki <= (k / phi)^2 / 4`` it does not
ring. Outside the layer ``w`` holds only through the reaching phase of a large heading error
(``|lambda e| >= phi``: before issue 34 it ran at ``phi sat(s / phi)`` there, charged at ``phi``
per second through a step's reaching phase, and agile boats overshot 12-13 %). Where the heading
error alone is inside the layer and only the rate ``r - r_d`` takes ``s`` out (a wave's yaw kick,
a jump of the setpoint's rate while avoidance turns the boat), ``w`` keeps charging at the edge's
rate ``phi``, so its rate does not drop from ``phi`` to 0 as ``|s|`` crosses ``phi``
(``surface_integral_rate``).

Surge: ``s_u = u - u_d``, ``T1 = D_u(u_w) - m k_u sat(s_u / phi_u) - m ki_u w_u``,
``w_u' = phi_u sat(s_u / phi_u)`` (frozen on saturation only, as before), ``D_u`` taken at the
surge through the water ``u_w`` when the navigation gives it.
``D_r`` uses the Nomoto model's linear yaw damping (with sway-yaw coupling: ``d_eff``).
"""

from __future__ import annotations

import math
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
    ki_psi_1_s2: float = 2.9
    ki_u_1_s2: float = 0.2
    psi_filter_rad_s: float = 0.2
    """Heading filter bandwidth (``usvdash.control.heading_filter``; 0: raw readings)."""

    POSITIVE: ClassVar[tuple[str, ...]] = (
        "lambda_1_s", "k_psi_rad_s2", "phi_psi_rad_s", "k_u_m_s2", "phi_u_m_s", "tau_rd_s",
    )
    NON_NEGATIVE: ClassVar[tuple[str, ...]] = (
        "psi_filter_rad_s", "rd_max_rad_s", "ki_psi_1_s2", "ki_u_1_s2")


def surface_integral_rate(s_rad_s: float, e_psi_rad: float, lambda_1_s: float,
                          phi_rad_s: float) -> float:
    """``w'`` of the heading surface integral (module docstring), before the mixer's clip rule."""
    if abs(s_rad_s) < phi_rad_s:
        return s_rad_s
    if abs(lambda_1_s * e_psi_rad) < phi_rad_s:
        return math.copysign(phi_rad_s, s_rad_s)
    return 0.0


class SmcController(BaseController):
    """Sliding mode on heading (s = r - r_d + lambda e) and surge, boundary layer ``sat(s/phi)``."""

    name = "smc"
    gains_cls = SmcGains

    def reset(self) -> None:
        super().reset()
        self._psi_d_prev: float | None = None
        self._r_d = 0.0
        self._w_psi = 0.0
        self._w_u = 0.0

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """Start ``r_d`` from the current yaw rate; the surface integrals start at zero."""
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
        base2 = (
            p.yaw_drag_n_m(r)
            - p.i_kg_m2 * g.lambda_1_s * (r - self._r_d)
            - p.i_kg_m2 * g.k_psi_rad_s2 * sat(s / g.phi_psi_rad_s)
        ) / p.arm_m
        s_u = state.u_m_s - setpoint.u_m_s
        u_w = state.u_water_m_s
        u_ff = state.u_m_s if u_w is None or not math.isfinite(u_w) else u_w
        base1 = p.surge_drag_n(u_ff) - p.m_kg * g.k_u_m_s2 * sat(s_u / g.phi_u_m_s)
        k2 = p.i_kg_m2 * g.ki_psi_1_s2 / p.arm_m
        k1 = p.m_kg * g.ki_u_1_s2
        d1, d2 = base1 - k1 * self._w_u, base2 - k2 * self._w_psi
        got1, got2 = self.mixer.achievable(d1, d2)
        # Charging w with s > 0 lowers the output: freeze when the output is clipped low, and
        # through the reaching phase of a large heading error (charging there overshoots).
        if not (d2 != got2 and s * (d2 - got2) < 0):
            self._w_psi += surface_integral_rate(s, e_psi, g.lambda_1_s, g.phi_psi_rad_s) * dt_s
        if not (d1 != got1 and s_u * (d1 - got1) < 0):
            self._w_u += g.phi_u_m_s * sat(s_u / g.phi_u_m_s) * dt_s
        return Wrench(base1 - k1 * self._w_u, base2 - k2 * self._w_psi)
