"""LQR on the error state with integral action; gains from the algebraic Riccati equation.

The paper's linear model, ``x = [u, psi, r]``, ``w = [T1, T2]``, linearised about ``u0``:

    A = [[-d_u / m, 0, 0], [0, 0, 1], [0, 0, -d_r1 / I]],    B = [[1 / m, 0], [0, 0], [0, l / I]]
    d_u = d_u1 + 2 d_u2 u0  (the slope of the surge drag at u0)

``u`` has no restoring term, so we regulate the error state and add integrators (REFERENCE.md 4):

    x_e = [u - u_d, wrap(psi - psi_d), r, z_u, z_psi],   z_u' = u - u_d,   z_psi' = wrap(psi - psi_d)
    A_a = [[A, 0], [C, 0]],  C = [[1, 0, 0], [0, 1, 0]],   B_a = [[B], [0]]

Bryson weights ``Q = diag(1 / x_max^2)``, ``R = diag(1 / w_max^2)``; ``P`` solves
``A_a' P + P A_a - P B_a R^-1 B_a' P + Q = 0`` (scipy.linalg.solve_continuous_are) and
``K = R^-1 B_a' P``. The law is

    w = [D_u(u_d), 0] - K x_e

with the nonlinear drag at the set speed as feed-forward. The integrators are frozen while the
mixer clips a channel in the direction that would charge them further (anti-windup), and run
only inside an error zone (``|e_psi| <= z_zone_psi_rad``, ``|e_u| <= z_zone_u_m_s``: integral
separation, so a large initial turn does not charge an integral that then overshoots).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.linalg

from usvdash.control.base import BaseController, Plant
from usvdash.types import Setpoint, VehicleState, Wrench, wrap_angle


@dataclass(frozen=True)
class LqrGains:
    """Bryson maxima (the error each state may reach, the thrust each channel may use)."""

    u_max_m_s: float = 1.0
    psi_max_rad: float = 1.0
    r_max_rad_s: float = 2.0
    z_u_max_m: float = 1.5
    z_psi_max_rad_s: float = 3.0
    t1_max_n: float = 100.0
    t2_max_n: float = 75.0
    u0_m_s: float = 1.0
    z_zone_psi_rad: float = 0.2
    z_zone_u_m_s: float = 0.3

    POSITIVE: ClassVar[tuple[str, ...]] = (
        "u_max_m_s", "psi_max_rad", "r_max_rad_s", "z_u_max_m", "z_psi_max_rad_s",
        "t1_max_n", "t2_max_n",
    )
    NON_NEGATIVE: ClassVar[tuple[str, ...]] = ("u0_m_s", "z_zone_psi_rad", "z_zone_u_m_s")


def design_matrices(
    plant: Plant, gains: LqrGains
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A_a, B_a, Q, R)`` of the augmented error system (5 states, 2 inputs)."""
    d_u = plant.d_u1 + 2.0 * plant.d_u2 * gains.u0_m_s
    a = np.array(
        [[-d_u / plant.m_kg, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -plant.d_r1 / plant.i_kg_m2]]
    )
    b = np.array([[1.0 / plant.m_kg, 0.0], [0.0, 0.0], [0.0, plant.arm_m / plant.i_kg_m2]])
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

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.k = lqr_gain(*design_matrices(self.plant, self.gains))
        # Plain floats: a 2x5 product in Python is faster than numpy's call overhead.
        self._k = tuple(tuple(float(v) for v in row) for row in self.k)

    def reset(self) -> None:
        super().reset()
        self._z_u = 0.0
        self._z_psi = 0.0

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """Solve ``K_z z = w_ff - K_x x - wrench`` for the two integrator states."""
        e = self._errors(state, setpoint)
        k = self.k
        target = np.array([self.plant.surge_drag_n(setpoint.u_m_s), 0.0]) - k[:, :3] @ e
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

    def _law(self, e_u: float, e_psi: float, r: float, ff1: float) -> tuple[float, float]:
        (k10, k11, k12, k13, k14), (k20, k21, k22, k23, k24) = self._k
        t1 = ff1 - (k10 * e_u + k11 * e_psi + k12 * r + k13 * self._z_u + k14 * self._z_psi)
        t2 = -(k20 * e_u + k21 * e_psi + k22 * r + k23 * self._z_u + k24 * self._z_psi)
        return t1, t2

    def _step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench:
        e_u = state.u_m_s - setpoint.u_m_s
        e_psi = wrap_angle(state.psi_rad - setpoint.psi_rad)
        ff1 = self.plant.surge_drag_n(setpoint.u_m_s)
        d1, d2 = self._law(e_u, e_psi, state.r_rad_s, ff1)
        got1, got2 = self.mixer.achievable(d1, d2)
        # Integrating a positive error lowers the output; freeze when the output is clipped low.
        g = self.gains
        if abs(e_u) <= g.z_zone_u_m_s and not (
            d1 != got1 and e_u * (d1 - got1) < 0
        ):
            self._z_u += e_u * dt_s
        if abs(e_psi) <= g.z_zone_psi_rad and not (
            d2 != got2 and e_psi * (d2 - got2) < 0
        ):
            self._z_psi += e_psi * dt_s
        return Wrench(*self._law(e_u, e_psi, state.r_rad_s, ff1))
