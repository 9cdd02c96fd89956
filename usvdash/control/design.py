"""Gains from the model: what every controller derives from the vehicle and thruster settings.

The yaw model the linear designs use is the first-order Nomoto model at the cruise speed ``U``,
reduced from the linearised sway-yaw subsystem (Fossen 2011, *Handbook of Marine Craft
Hydrodynamics and Motion Control*, sections 7.2 and 12.2):

    m22 v' = -d_v v - m U r,       I r' = -c U v - d_r r + l T2
    T r' + r = K T2,   K = l / d_eff,   T = I_eff / d_eff
    d_eff = d_r - m c U^2 / d_v,   I_eff = I + m c U^2 m22 / d_v^2

``d_eff < 0`` (``K, T < 0``) is a straight-line unstable hull. In newtons of ``T2``:
``J = I_eff / l`` (N s^2/rad) and ``D = d_eff / l`` (N s/rad), so ``J r' + D r = T2``.

The thrust budget at cruise: ``T1c = D_u(U)`` holds the speed, and yaw-first mixing (``Mixer``) leaves
``T2_avail = min(max - min, 2 max - T1c, T1c - 2 min)`` for turning.

Design rules (docs/control.md, "Gains from the model"):

- PID, pole placement on Nomoto (as Fossen 2011, section 12.2.6, but all three poles placed):
  ``J s^3 + (D + kd) s^2 + kp s + ki = J (s + wn)^3``, so ``kp = 3 J wn^2``, ``kd = 3 J wn - D``,
  ``ki = J wn^3``, with ``wn = min(wn_max, sqrt(T2_avail / (3 J e_ref)))``: an ``e_ref``
  (0.2 rad) error takes the whole yaw budget (a larger step saturates briefly; the conditional
  integration holds the integrator meanwhile). Surge PI on ``m u' + d_lin (u - U) = T1 - D_u(U)``:
  ``kp_u = 2 w_u m - d_lin``, ``ki_u = m w_u^2``, ``w_u = 1 rad/s``. The integrators hold while
  the error decays faster than ``6 / wn`` (``usvdash.control.base.decaying``).
- LQR: Bryson weights from the boat's time constants and limits, linearised at the cruise
  speed, the Nomoto ``J, D`` in ``A, B``: ``T1_max = 2 max_n``, ``T2_max = T2_avail``, and heading
  maxima that put the Riccati gain's heading poles at the PID's triple pole ``-wn``
  (``lqr_defaults``); the heading integrator holds where the proportional action alone takes
  ``T2_avail`` (``|e| > T2_avail / K_psi``).
- SMC: model-based by construction (its equivalent control uses ``I``, ``l`` and the drag with
  ``d_eff``); the reaching gains are accelerations and stay as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.config import ThrusterSettings, VehicleSettings

E_REF_RAD = 0.2
"""Heading error at which the PID's proportional action takes the whole yaw budget."""
WN_MAX_RAD_S = 1.4
"""Upper bound of the heading bandwidth (thruster lag and the 50 Hz loop leave margin below it)."""


@dataclass(frozen=True)
class Nomoto:
    """First-order Nomoto model ``T r' + r = K T2`` at one speed, and its Newton form."""

    k_rad_s_n: float
    """K: steady yaw rate per newton of differential thrust (negative: unstable hull)."""
    t_s: float
    """T: the yaw time constant (negative: unstable hull)."""
    inertia_n_s2_rad: float
    """J = T / K = I_eff / l."""
    damping_n_s_rad: float
    """D = 1 / K = d_eff / l."""


def nomoto(v: VehicleSettings, u_m_s: float) -> Nomoto:
    """The first-order Nomoto model of the linearised sway-yaw subsystem at surge ``u_m_s``.

    With ``a11 = d_v / m22``, ``a12 = m U / m22``, ``a21 = c U / I``, ``a22 = d_r / I``:
    ``r/T2 = (l / I) (s + a11) / ((s + a11)(s + a22) - a12 a21)``, so
    ``K = l a11 / (I det)``, ``T = (a11 + a22) / det - 1 / a11`` with ``det = a11 a22 - a12 a21``
    (Nomoto's ``T = T1 + T2 - T3``). Without coupling ``K = l / d_r``, ``T = I / d_r``.
    """
    m = v.mass_kg
    m22 = v.mass_kg + v.added_mass_sway_kg
    i = v.izz_kg_m2 + v.added_mass_yaw_kg_m2
    l_m = v.thruster_arm_m
    d_r = v.yaw_drag_lin_n_m_s
    c = v.yaw_sway_coupling_kg
    d_v = v.sway_drag_lin_n_s_m
    if c == 0.0 or d_v <= 0.0:
        d_eff, i_eff = d_r, i
    else:
        a11, a12, a21 = d_v / m22, m * u_m_s / m22, c * u_m_s / i
        d_eff = d_r - i * a12 * a21 / a11  # = d_r - m c U^2 / d_v
        i_eff = i * (1.0 + a12 * a21 / a11**2)
    if abs(d_eff) < 1e-6 * max(i_eff, 1.0):  # marginal hull: a pure integrator
        d_eff = 1e-6 * max(i_eff, 1.0)
    return Nomoto(l_m / d_eff, i_eff / d_eff, i_eff / l_m, d_eff / l_m)


def surge_drag_n(v: VehicleSettings, u_m_s: float) -> float:
    return v.surge_drag_lin_n_s_m * u_m_s + v.surge_drag_quad_n_s2_m2 * abs(u_m_s) * u_m_s


def yaw_budget_n(v: VehicleSettings, thrusters: ThrusterSettings) -> float:
    """``T2_avail`` at the cruise speed (yaw-first mixing), at least 20% of ``max - min``."""
    lo, hi = thrusters.min_n, thrusters.max_n
    t1c = surge_drag_n(v, v.cruise_speed_m_s)
    avail = min(hi - lo, 2.0 * hi - t1c, t1c - 2.0 * lo)
    return max(avail, 0.2 * (hi - lo))


def heading_bandwidth_rad_s(v: VehicleSettings, thrusters: ThrusterSettings) -> float:
    """``wn = min(wn_max, sqrt(T2_avail / (3 J e_ref)))``: an ``e_ref`` step does not saturate."""
    j = nomoto(v, v.cruise_speed_m_s).inertia_n_s2_rad
    return min(WN_MAX_RAD_S, math.sqrt(yaw_budget_n(v, thrusters) / (3.0 * j * E_REF_RAD)))


def pid_defaults(v: VehicleSettings, thrusters: ThrusterSettings) -> dict[str, float]:
    """PID gains by pole placement on the Nomoto model: a triple pole at ``-wn``.

    ``J s^3 + (D + kd) s^2 + kp s + ki = J (s + wn)^3`` gives ``kp = 3 J wn^2``,
    ``kd = 3 J wn - D``, ``ki = J wn^3``.
    """
    nm = nomoto(v, v.cruise_speed_m_s)
    j, d = nm.inertia_n_s2_rad, nm.damping_n_s_rad
    wn = heading_bandwidth_rad_s(v, thrusters)
    kp = 3.0 * j * wn * wn
    kd = max(3.0 * j * wn - d, 0.0)
    m = v.mass_kg + v.added_mass_surge_kg
    u0 = v.cruise_speed_m_s
    d_lin = v.surge_drag_lin_n_s_m + 2.0 * v.surge_drag_quad_n_s2_m2 * u0
    w_u = 1.0
    kp_u = max(2.0 * w_u * m - d_lin, 0.2 * m * w_u)
    return {
        "kp_psi_n_rad": kp, "kd_psi_n_s_rad": kd, "ki_psi_n_rad_s": j * wn**3,
        "i_hold_tau_s": 6.0 / wn,
        "i_psi_max_n": 0.5 * (thrusters.max_n - thrusters.min_n),
        "kp_u_n_s_m": kp_u, "ki_u_n_m": m * w_u * w_u, "i_u_max_n": 0.4 * 2.0 * thrusters.max_n,
    }


def lqr_defaults(v: VehicleSettings, thrusters: ThrusterSettings) -> dict[str, float]:
    """Bryson maxima that put the LQR's heading poles where the PID's are, on any boat.

    The symmetric root locus of ``J s^3 + D s^2`` (from ``T2`` to ``z_psi``) with
    ``Q = diag(q_psi, q_r, q_z)``, ``R = 1 / T2_avail^2`` is ``R p(s) p(-s) + q(s)``; setting it
    to ``R J^2 (wn^2 - s^2)^3`` gives ``q_z = R J^2 wn^6``, ``q_psi = 3 R J^2 wn^4``,
    ``q_r = R (3 J^2 wn^2 - D^2)``, so the Riccati gain places a triple pole at ``-wn`` (the
    PID's bandwidth: an ``e_ref`` error takes the yaw budget). Fixed maxima gave a boat with
    four times the inertia a heading loop three times slower and an integrator ten times
    slower (issue 34). ``q_r`` is kept >= 10 % of ``R J^2 wn^2`` (a heavily damped hull).
    The heading integrator's zone ``T2_avail / K_psi = T2_avail / (3 J wn^2)`` is where the
    proportional action alone takes the budget (``e_ref`` unless ``wn`` is capped). Surge keeps
    Bryson's maxima on the thruster limits (``T1_max = 2 max_n``).
    """
    nm = nomoto(v, v.cruise_speed_m_s)
    j, d = nm.inertia_n_s2_rad, nm.damping_n_s_rad
    wn = heading_bandwidth_rad_s(v, thrusters)
    t2 = yaw_budget_n(v, thrusters)
    q_r = max(3.0 * (j * wn) ** 2 - d * d, 0.1 * (j * wn) ** 2)  # in units of R
    return {
        "z_hold_tau_s": 6.0 / wn,
        "t1_max_n": 2.0 * thrusters.max_n,
        "t2_max_n": t2,
        "psi_max_rad": t2 / (math.sqrt(3.0) * j * wn * wn),
        "r_max_rad_s": t2 / math.sqrt(q_r),
        "z_psi_max_rad_s": t2 / (j * wn**3),
        "z_zone_psi_rad": t2 / (3.0 * j * wn * wn),
        "u0_m_s": v.cruise_speed_m_s,
    }
