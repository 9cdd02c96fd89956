"""3-DOF surge/sway/yaw dynamics of the twin-thruster USV, integrated with RK4.

The paper's model (m u' = T_L + T_R, Izz r' = l (T_R - T_L)) plus what makes it credible
(Fossen's Otter practice, REFERENCE.md section 3): added mass, linear + quadratic drag,
thrusters with dead-band, limits and a first-order lag, and a constant ocean current.

Body frame: x forward, y left, z up; ``psi`` CCW from east. Velocities ``u, v`` are
relative to the water; the current is added in the kinematics (irrotational current):

    (m + m11) u' = T_L + T_R - (d_u u + d_uu |u| u) + m v r + X_ext
    (m + m22) v' =           - (d_v v + d_vv |v| v) - m u r + Y_ext
    (Izz + m66) r' = l (T_R - T_L) - (d_r r + d_rr |r| r) - c u v + N_ext
    x' = u cos(psi) - v sin(psi) + Vc_x,   y' = u sin(psi) + v cos(psi) + Vc_y,   psi' = r

so ``T_R > T_L`` gives a positive (left, CCW) yaw rate. ``c`` (``yaw_sway_coupling_kg``, 0 for
the reference boat) is a Munk-type moment: a boat turning left skids right (``v < 0``) and the
moment turns it further, so the straight line is unstable when ``m c u^2 > d_v d_r``
(linearised sway-yaw subsystem, Fossen 2011 ch. 7). Plain floats on purpose: the step
runs ~100 times per simulated second and NumPy's per-call overhead would dominate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.config import ThrusterSettings, VehicleSettings

State = tuple[float, float, float, float, float, float]
"""``(x_m, y_m, psi_rad, u_m_s, v_m_s, r_rad_s)`` in the world (pose) and body (velocity) frames."""


@dataclass(frozen=True)
class HullParams:
    """Rigid-body + added-mass inertia and drag coefficients, read once from the settings."""

    mass_kg: float
    m_surge_kg: float
    m_sway_kg: float
    i_yaw_kg_m2: float
    arm_m: float
    du: float
    duu: float
    dv: float
    dvv: float
    dr: float
    drr: float
    nuv: float = 0.0

    @classmethod
    def from_settings(cls, v: VehicleSettings) -> HullParams:
        return cls(
            mass_kg=v.mass_kg,
            m_surge_kg=v.mass_kg + v.added_mass_surge_kg,
            m_sway_kg=v.mass_kg + v.added_mass_sway_kg,
            i_yaw_kg_m2=v.izz_kg_m2 + v.added_mass_yaw_kg_m2,
            arm_m=v.thruster_arm_m,
            du=v.surge_drag_lin_n_s_m,
            duu=v.surge_drag_quad_n_s2_m2,
            dv=v.sway_drag_lin_n_s_m,
            dvv=v.sway_drag_quad_n_s2_m2,
            dr=v.yaw_drag_lin_n_m_s,
            drr=v.yaw_drag_quad_n_m_s2,
            nuv=v.yaw_sway_coupling_kg,
        )

    def surge_drag_n(self, u_m_s: float) -> float:
        """``d_u u + d_uu |u| u``: the total thrust that holds surge speed ``u`` in still water."""
        return self.du * u_m_s + self.duu * abs(u_m_s) * u_m_s

    def steady_speed_m_s(self, total_thrust_n: float) -> float:
        """Speed where thrust equals drag: the positive root of ``d_uu u^2 + d_u u = T``."""
        t = abs(total_thrust_n)
        if self.duu == 0.0:
            u = t / self.du if self.du > 0 else math.inf
        else:
            u = (-self.du + math.sqrt(self.du * self.du + 4.0 * self.duu * t)) / (2.0 * self.duu)
        return math.copysign(u, total_thrust_n)


def derivative(
    s: State,
    hull: HullParams,
    t_left_n: float,
    t_right_n: float,
    ext: tuple[float, float, float],
    current: tuple[float, float],
) -> State:
    """Time derivative of the state; ``ext`` = external body force/moment (X, Y, N), e.g. wind."""
    _, _, psi, u, v, r = s
    c, sn = math.cos(psi), math.sin(psi)
    m = hull.mass_kg
    du = (t_left_n + t_right_n - hull.du * u - hull.duu * abs(u) * u + m * v * r + ext[0]) / hull.m_surge_kg
    dv = (-hull.dv * v - hull.dvv * abs(v) * v - m * u * r + ext[1]) / hull.m_sway_kg
    dr = (hull.arm_m * (t_right_n - t_left_n) - hull.dr * r - hull.drr * abs(r) * r
          - hull.nuv * u * v + ext[2]) / hull.i_yaw_kg_m2
    return (u * c - v * sn + current[0], u * sn + v * c + current[1], r, du, dv, dr)


def rk4_step(
    s: State,
    dt_s: float,
    hull: HullParams,
    t_left_n: float,
    t_right_n: float,
    ext: tuple[float, float, float] = (0.0, 0.0, 0.0),
    current: tuple[float, float] = (0.0, 0.0),
) -> State:
    """One classical Runge-Kutta step, inputs held constant over ``dt_s`` (zero-order hold)."""
    h2 = 0.5 * dt_s
    k1 = derivative(s, hull, t_left_n, t_right_n, ext, current)
    s2 = tuple(a + h2 * b for a, b in zip(s, k1, strict=True))
    k2 = derivative(s2, hull, t_left_n, t_right_n, ext, current)  # type: ignore[arg-type]
    s3 = tuple(a + h2 * b for a, b in zip(s, k2, strict=True))
    k3 = derivative(s3, hull, t_left_n, t_right_n, ext, current)  # type: ignore[arg-type]
    s4 = tuple(a + dt_s * b for a, b in zip(s, k3, strict=True))
    k4 = derivative(s4, hull, t_left_n, t_right_n, ext, current)  # type: ignore[arg-type]
    h6 = dt_s / 6.0
    return tuple(  # type: ignore[return-value]
        a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
    )


class ThrusterModel:
    """Per-side thruster: dead-band, then limits ``[min_n, max_n]``, then a first-order lag.

    A thrust mismatch ``asymmetry = a`` scales what each side delivers: the right ``(1 + a)``,
    the left ``(1 - a)`` times the lagged thrust (``applied``).

    The lag is discretised exactly, ``T += (1 - exp(-dt/tau)) (T_cmd - T)``: a convex blend of
    two values inside the limits, so the applied thrust can never leave them.
    """

    def __init__(self, settings: ThrusterSettings) -> None:
        self.min_n, self.max_n = settings.min_n, settings.max_n
        self.deadband_n, self.lag_s = settings.deadband_n, settings.lag_s
        self.gain_left = 1.0 - settings.asymmetry
        self.gain_right = 1.0 + settings.asymmetry
        self.left_n = 0.0
        self.right_n = 0.0
        self._alpha_dt = -1.0
        self._alpha = 1.0

    def shape(self, command_n: float) -> float:
        """Dead-band and saturation of one command (NaN counts as zero: fail safe)."""
        if not math.isfinite(command_n):
            if math.isnan(command_n):
                return 0.0
            return self.max_n if command_n > 0 else self.min_n
        if abs(command_n) < self.deadband_n:
            return 0.0
        return min(self.max_n, max(self.min_n, command_n))

    def update(self, left_cmd_n: float, right_cmd_n: float, dt_s: float) -> tuple[float, float]:
        """Advance the lag by ``dt_s`` toward the shaped commands; returns the applied thrusts."""
        if dt_s != self._alpha_dt:
            self._alpha_dt = dt_s
            self._alpha = 1.0 if self.lag_s <= 0 else 1.0 - math.exp(-dt_s / self.lag_s)
        a = self._alpha
        self.left_n += a * (self.shape(left_cmd_n) - self.left_n)
        self.right_n += a * (self.shape(right_cmd_n) - self.right_n)
        # Guard against rounding a hair outside the limits.
        self.left_n = min(self.max_n, max(self.min_n, self.left_n))
        self.right_n = min(self.max_n, max(self.min_n, self.right_n))
        if self.gain_left != 1.0 or self.gain_right != 1.0:
            return self.gain_left * self.left_n, self.gain_right * self.right_n
        return self.left_n, self.right_n

    def reset(self) -> None:
        self.left_n = 0.0
        self.right_n = 0.0
