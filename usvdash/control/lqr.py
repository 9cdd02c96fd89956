"""LQR on the error state with integral action; gains from the algebraic Riccati equation.

The paper's linear model, ``x = [u, psi, r]``, ``w = [T1, T2]``, linearised about ``u0``:

    A = [[-d_u / m, 0, 0], [0, 0, 1], [0, 0, -D / J]],    B = [[1 / m, 0], [0, 0], [0, 1 / J]]
    d_u = d_u1 + 2 d_u2 u0  (the slope of the surge drag at u0, the cruise speed by default)

with the Nomoto model's ``J = I_eff / l`` and ``D = d_eff / l`` (``usvdash.control.design``;
``l / I`` and ``d_r1 / I`` without sway-yaw coupling).

``u`` has no restoring term, so we regulate the error state and add integrators (REFERENCE.md 4):

    x_e = [u - u_d, wrap(psi - psi_d), r, z_u, z_psi],   z_u' = u - u_d,   z_psi' = wrap(psi - psi_d)
    A_a = [[A, 0], [C, 0]],  C = [[1, 0, 0], [0, 1, 0]],   B_a = [[B], [0]]

Bryson weights ``Q = diag(1 / x_max^2)``, ``R = diag(1 / w_max^2)``; the maxima are derived from
the boat's own time constants and limits (``usvdash.control.design.lqr_defaults``): surge
``T1_max = 2 max_n``, heading ``T2_max`` the yaw budget at cruise and ``psi_max, r_max, z_psi_max``
such that the heading loop has a triple pole at the PID's bandwidth ``-wn`` on every boat. ``P``
solves ``A_a' P + P A_a - P B_a R^-1 B_a' P + Q = 0`` (scipy.linalg.solve_continuous_are) and
``K = R^-1 B_a' P``. The law is

    w = [D_u(u_d), quad_yaw_ff d_r2 |r| r / l + rd_ff D r_d] - K x_e     (x_e with r - r_d)

with the nonlinear drag at the speed through the water as feed-forward (``D_u(u_d - (u - u_w))``
when the navigation gives ``u_w``). The integrators are frozen while the mixer clips a channel in
the direction that would charge them further (conditional integration). The heading integrator
also stops outside ``|e_psi| <= z_zone_psi_rad``, derived as ``T2_max / K_psi``: the error at
which the proportional action alone takes the whole yaw budget, i.e. where the linear design
ends and the mixer saturates (without it the first moments of a large step, before the boat
turns, discharged the thrust mismatch the integrator held: 10-25 % overshoot on a large boat;
``z_zone_u_m_s`` is off by default). The heading
integrator also holds while the error decays by itself faster than ``z_hold_tau_s``
(``e e' < -e^2 / tau``, ``e' = r - r_d``; ``usvdash.control.base.decaying``), so a step does not
charge it. ``quad_yaw_ff`` (off by default: with the thruster lag it
costs overshoot) feeds the quadratic yaw drag forward; ``rd_ff`` the turn at the setpoint's rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.linalg

from usvdash.config import ThrusterSettings, VehicleSettings
from usvdash.control.base import BaseController, Plant, SetpointRate, decaying
from usvdash.control.design import lqr_defaults
from usvdash.types import Setpoint, VehicleState, Wrench, wrap_angle


@dataclass(frozen=True)
class LqrGains:
    """Bryson maxima (the error each state may reach, the thrust each channel may use); the
    defaults are what ``lqr_defaults`` derives for the reference boat."""

    u_max_m_s: float = 1.0
    psi_max_rad: float = 0.6205
    r_max_rad_s: float = 0.9105
    z_u_max_m: float = 1.5
    z_psi_max_rad_s: float = 0.7676
    t1_max_n: float = 100.0
    t2_max_n: float = 62.35
    u0_m_s: float = 1.5
    z_zone_psi_rad: float = 0.3582
    z_zone_u_m_s: float = math.inf
    z_hold_tau_s: float = 4.29
    tau_rd_s: float = 0.5
    rd_max_rad_s: float = 0.5
    quad_yaw_ff: float = 0.0
    rd_ff: float = 1.0
    psi_filter_rad_s: float = 0.2
    """Heading filter bandwidth (``usvdash.control.heading_filter``; 0: raw readings)."""

    POSITIVE: ClassVar[tuple[str, ...]] = (
        "u_max_m_s", "psi_max_rad", "r_max_rad_s", "z_u_max_m", "z_psi_max_rad_s",
        "t1_max_n", "t2_max_n", "z_hold_tau_s", "tau_rd_s",
    )
    NON_NEGATIVE: ClassVar[tuple[str, ...]] = (
        "psi_filter_rad_s",
        "u0_m_s", "z_zone_psi_rad", "z_zone_u_m_s", "quad_yaw_ff", "rd_ff", "rd_max_rad_s",
    )


def design_matrices(
    plant: Plant, gains: LqrGains
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A_a, B_a, Q, R)`` of the augmented error system (5 states, 2 inputs)."""
    d_u = plant.d_u1 + 2.0 * plant.d_u2 * gains.u0_m_s
    i_eff = plant.i_eff_kg_m2
    a = np.array(
        [[-d_u / plant.m_kg, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -plant.d_r1_eff / i_eff]]
    )
    b = np.array([[1.0 / plant.m_kg, 0.0], [0.0, 0.0], [0.0, plant.arm_m / i_eff]])
    c = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    a_aug = np.block([[a, np.zeros((3, 2))], [c, np.zeros((2, 2))]])
    b_aug = np.vstack([b, np.zeros((2, 2))])
    x_max = [gains.u_max_m_s, gains.psi_max_rad, gains.r_max_rad_s, gains.z_u_max_m,
             gains.z_psi_max_rad_s]
    q = np.diag([1.0 / v**2 for v in x_max])
    r = np.diag([1.0 / gains.t1_max_n**2, 1.0 / gains.t2_max_n**2])
    return a_aug, b_aug, q, r


def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``K = R^-1 B' P`` with ``P`` from the continuous algebraic Riccati equation."""
    p = scipy.linalg.solve_continuous_are(a, b, q, r)
    return np.linalg.solve(r, b.T @ p)


class LqrController(BaseController):
    """LQR with integral action on surge and heading error, Bryson weights, drag feed-forward."""

    name = "lqr"
    gains_cls = LqrGains

    @staticmethod
    def derive(vehicle: VehicleSettings, thrusters: ThrusterSettings) -> dict[str, float]:
        return lqr_defaults(vehicle, thrusters)

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.k = lqr_gain(*design_matrices(self.plant, self.gains))
        # Plain floats: a 2x5 product in Python is faster than numpy's call overhead.
        self._k = tuple(tuple(float(v) for v in row) for row in self.k)

    def reset(self) -> None:
        super().reset()
        self._z_u = 0.0
        self._z_psi = 0.0
        self._rate = SetpointRate(self.gains.tau_rd_s, self.gains.rd_max_rad_s)

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """Solve ``K_z z = w_ff - K_x x - wrench`` for the two integrator states."""
        e = self._errors(state, setpoint)
        k = self.k
        ff1 = self.plant.surge_drag_n(self.plant.feedforward_speed_m_s(state, setpoint.u_m_s))
        self._rate.reset(state.r_rad_s, setpoint.psi_rad)
        r_d = self.gains.rd_ff * self._rate.r_d_rad_s
        e[2] -= r_d
        t2_ff = self._quad_yaw_n(state.r_rad_s) + self._turn_n(self._rate.r_d_rad_s)
        target = np.array([ff1, t2_ff]) - k[:, :3] @ e
        rhs = target - np.array([wrench.t1_n, wrench.t2_n])
        z, *_ = np.linalg.lstsq(k[:, 3:], rhs, rcond=None)
        self._z_u, self._z_psi = float(z[0]), float(z[1])

    @staticmethod
    def _errors(state: VehicleState, setpoint: Setpoint) -> np.ndarray:
        return np.array([
            state.u_m_s - setpoint.u_m_s,
            wrap_angle(state.psi_rad - setpoint.psi_rad),
            state.r_rad_s,
        ])

    def _quad_yaw_n(self, r: float) -> float:
        """``d_r2 |r| r / l``: the quadratic yaw drag the linear model leaves out, fed forward."""
        p = self.plant
        return self.gains.quad_yaw_ff * p.d_r2 * abs(r) * r / p.arm_m

    def _law(
        self, e_u: float, e_psi: float, r: float, ff1: float, r_d: float = 0.0
    ) -> tuple[float, float]:
        (k10, k11, k12, k13, k14), (k20, k21, k22, k23, k24) = self._k
        r_d = self.gains.rd_ff * r_d
        t1 = ff1 - (
            k10 * e_u + k11 * e_psi + k12 * (r - r_d) + k13 * self._z_u + k14 * self._z_psi)
        t2 = self._quad_yaw_n(r) + self._turn_n(r_d) - (
            k20 * e_u + k21 * e_psi + k22 * (r - r_d) + k23 * self._z_u + k24 * self._z_psi)
        return t1, t2

    def _turn_n(self, r_d: float) -> float:
        """``rd_ff D r_d``: the linear yaw drag of a steady turn at the setpoint's rate."""
        return self.gains.rd_ff * self.plant.d_r1_eff / self.plant.arm_m * r_d

    def _step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench:
        e_u = state.u_m_s - setpoint.u_m_s
        e_psi = wrap_angle(state.psi_rad - setpoint.psi_rad)
        r_d = self._rate.update(setpoint.psi_rad, dt_s)
        ff1 = self.plant.surge_drag_n(self.plant.feedforward_speed_m_s(state, setpoint.u_m_s))
        d1, d2 = self._law(e_u, e_psi, state.r_rad_s, ff1, r_d)
        got1, got2 = self.mixer.achievable(d1, d2)
        # Integrating a positive error lowers the output; freeze when the output is clipped low.
        g = self.gains
        if abs(e_u) <= g.z_zone_u_m_s and not (
            d1 != got1 and e_u * (d1 - got1) < 0
        ):
            self._z_u += e_u * dt_s
        if abs(e_psi) <= g.z_zone_psi_rad and not (
            (d2 != got2 and e_psi * (d2 - got2) < 0)
            or decaying(e_psi, state.r_rad_s - r_d, g.z_hold_tau_s)
        ):
            self._z_psi += e_psi * dt_s
        return Wrench(*self._law(e_u, e_psi, state.r_rad_s, ff1, r_d))
