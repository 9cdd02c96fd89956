"""From the fits to vehicle settings the controllers derive their gains from (and back to truth).

With the second-order sway-yaw fit (``usvdash.identify.swayyaw``; the default), the settings are
written so that ``usvdash.control.design.nomoto`` gives back the fitted model exactly:
``I = l / b``, ``d_r = a22 I``, ``d_r2 = beta I``, ``d_v = a11 m22``, ``c = g m22 I / (m U^2)``
(``m22`` from the surge inertia with the prior's added-mass ratios). Without it (first order):

The fits see the surge inertia ``m = mass + m11``, the Nomoto ``K, T, n`` and the asymmetry;
what the settings split further (rigid vs added mass, sway) is kept from the prior settings,
scaled the same way (``m11 / mass`` and ``m66 / Izz`` as in the prior). With ``J = T / K`` and
``D = 1 / K`` (newtons of ``T2``):

    I_eff = l J,   d_eff = l D,   d_r2 = n d_eff

A hull with ``d_eff < 0`` (straight-line unstable) is written as a positive yaw damping
``d_r = |d_eff|`` plus the sway-yaw coupling that gives ``d_eff`` at the zig-zag speed ``U``:
``c = (d_r - d_eff) d_v / (m U^2)`` (``usvdash.control.design.nomoto``).
"""

from __future__ import annotations

from dataclasses import dataclass

from usvdash.config import VehicleSettings
from usvdash.control.design import nomoto
from usvdash.identify.fit import SurgeFit, YawFit
from usvdash.identify.swayyaw import SwayYawFit


@dataclass(frozen=True)
class Identified:
    surge: SurgeFit
    yaw: YawFit
    speed_m_s: float
    """Mean surge speed of the zig-zag (where K and T hold)."""
    sway_yaw: SwayYawFit | None = None
    """The second-order model; None: only the first-order one was fitted."""
    rate_bias_rad_s: float = 0.0
    """The gyro bias found from the heading and taken off ``r`` before the fits."""


def identified_vehicle(fit: Identified, prior: VehicleSettings) -> VehicleSettings:
    """``prior`` with the identified surge, yaw and asymmetry parameters written in."""
    m = fit.surge.m_kg.value
    ratio_m = prior.added_mass_surge_kg / prior.mass_kg
    mass = m / (1.0 + ratio_m)
    l_m = prior.thruster_arm_m
    if fit.sway_yaw is not None:
        return _from_sway_yaw(fit, fit.sway_yaw, prior, mass)
    k, t = fit.yaw.k_rad_s_n.value, fit.yaw.t_s.value
    i_eff, d_eff = l_m * t / k, l_m / k
    d_r2 = max(0.0, fit.yaw.n_s_rad.value * d_eff)
    u = max(fit.speed_m_s, 0.1)
    if d_eff >= 0:
        d_r, c, i_total = d_eff, 0.0, i_eff
    else:
        d_r = -d_eff
        d_v, m22 = prior.sway_drag_lin_n_s_m, mass + prior.added_mass_sway_kg * mass / prior.mass_kg
        c = (d_r - d_eff) * d_v / (mass * u * u)
        i_total = max(i_eff - mass * c * u * u * m22 / d_v**2, 0.2 * i_eff)
    ratio_i = prior.added_mass_yaw_kg_m2 / prior.izz_kg_m2
    izz = i_total / (1.0 + ratio_i)
    thr = prior.thrusters.model_copy(update={"asymmetry": max(-0.5, min(0.5, fit.yaw.asymmetry.value))})
    out = prior.model_copy(update={
        "mass_kg": mass, "added_mass_surge_kg": m - mass,
        "added_mass_sway_kg": prior.added_mass_sway_kg * mass / prior.mass_kg,
        "izz_kg_m2": izz, "added_mass_yaw_kg_m2": i_total - izz,
        "surge_drag_lin_n_s_m": fit.surge.d1_n_s_m.value,
        "surge_drag_quad_n_s2_m2": fit.surge.d2_n_s2_m2.value,
        "yaw_drag_lin_n_m_s": d_r, "yaw_drag_quad_n_m_s2": d_r2, "yaw_sway_coupling_kg": c,
        "thrusters": thr,
    })
    return VehicleSettings.model_validate(out.model_dump())


def _from_sway_yaw(fit: Identified, sy: SwayYawFit, prior: VehicleSettings,
                   mass: float) -> VehicleSettings:
    i_total = prior.thruster_arm_m / sy.b_rad_s2_n.value
    m22 = mass * (1.0 + prior.added_mass_sway_kg / prior.mass_kg)
    d_vv = prior.sway_drag_quad_n_s2_m2 * m22 / (prior.mass_kg + prior.added_mass_sway_kg)
    if sy.sway is not None:  # measured: m22 = m / e, and d_vv = kv m22
        m22 = mass / max(sy.sway.mass_ratio.value, 1e-3)
        d_vv = sy.sway.kv_1_m.value * m22
    u = max(sy.speed_m_s, 0.1)
    ratio_i = prior.added_mass_yaw_kg_m2 / prior.izz_kg_m2
    izz = i_total / (1.0 + ratio_i)
    thr = prior.thrusters.model_copy(update={"asymmetry": max(-0.5, min(0.5, sy.asymmetry.value))})
    out = prior.model_copy(update={
        "mass_kg": mass, "added_mass_surge_kg": fit.surge.m_kg.value - mass,
        "added_mass_sway_kg": max(0.0, m22 - mass),
        "izz_kg_m2": izz, "added_mass_yaw_kg_m2": i_total - izz,
        "surge_drag_lin_n_s_m": fit.surge.d1_n_s_m.value,
        "surge_drag_quad_n_s2_m2": fit.surge.d2_n_s2_m2.value,
        "yaw_drag_lin_n_m_s": sy.a22_1_s.value * i_total,
        "yaw_drag_quad_n_m_s2": sy.beta_1_rad.value * i_total,
        "sway_drag_lin_n_s_m": sy.a11_1_s.value * m22, "sway_drag_quad_n_s2_m2": d_vv,
        "yaw_sway_coupling_kg": sy.g_1_s2.value * m22 * i_total / (mass * u * u),
        "thrusters": thr,
    })
    return VehicleSettings.model_validate(out.model_dump())


def with_windage(v: VehicleSettings, speed_m_s: float, air_density_kg_m3: float = 1.224
                 ) -> VehicleSettings:
    """``v`` with the air drag of its windage (``usvdash.sim.wind``, in still air) folded into the
    hull's drag, linearised at ``speed_m_s``: the simulator applies it on the boat's velocity
    through the water, so it is part of what a fit sees (``X = -kx |u| u``,
    ``Y = -ky U v``, ``N = -kn U v``)."""
    half_rho = 0.5 * air_density_kg_m3
    kx = half_rho * v.wind_cx * v.windage_front_m2
    ky = half_rho * v.wind_cy * v.windage_side_m2
    kn = half_rho * v.wind_cn * v.windage_side_m2 * v.length_m
    return v.model_copy(update={
        "surge_drag_quad_n_s2_m2": v.surge_drag_quad_n_s2_m2 + kx,
        "sway_drag_lin_n_s_m": v.sway_drag_lin_n_s_m + ky * speed_m_s,
        "yaw_sway_coupling_kg": v.yaw_sway_coupling_kg + kn,
    })


def true_parameters(v: VehicleSettings, speed_m_s: float, *, windage: bool = True) -> dict[str, float]:
    """What a perfect fit would give for the true boat ``v`` at the zig-zag speed (with the
    windage's air drag, ``with_windage``, unless ``windage=False``: the hull alone)."""
    if windage:
        v = with_windage(v, speed_m_s)
    nm = nomoto(v, speed_m_s)
    d_eff = nm.damping_n_s_rad * v.thruster_arm_m
    i_total = v.izz_kg_m2 + v.added_mass_yaw_kg_m2
    m22 = v.mass_kg + v.added_mass_sway_kg
    return {
        "b_rad_s2_n": v.thruster_arm_m / i_total, "a11_1_s": v.sway_drag_lin_n_s_m / m22,
        "a22_1_s": v.yaw_drag_lin_n_m_s / i_total,
        "g_1_s2": v.mass_kg * v.yaw_sway_coupling_kg * speed_m_s**2 / (m22 * i_total),
        "beta_1_rad": v.yaw_drag_quad_n_m_s2 / i_total,
        "m_kg": v.mass_kg + v.added_mass_surge_kg,
        "d1_n_s_m": v.surge_drag_lin_n_s_m, "d2_n_s2_m2": v.surge_drag_quad_n_s2_m2,
        "k_rad_s_n": nm.k_rad_s_n, "t_s": nm.t_s, "n_s_rad": v.yaw_drag_quad_n_m_s2 / d_eff,
        "k_over_t_rad_s2_n": nm.k_rad_s_n / nm.t_s, "asymmetry": v.thrusters.asymmetry,
        "kv_1_m": v.sway_drag_quad_n_s2_m2 / m22, "mass_ratio": v.mass_kg / m22,
        "c_over_i_1_m2": v.yaw_sway_coupling_kg / i_total,
    }
