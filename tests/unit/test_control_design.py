"""Gains from the model: Nomoto reduction, pole placement, Bryson weights, user overrides,
and the heading step on a foreign boat through the simulator (real controllers and mixer)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.config import ThrusterSettings, VehicleSettings
from usvdash.control import make_controller
from usvdash.control.base import BaseController
from usvdash.control.design import heading_bandwidth_rad_s, nomoto, pid_defaults, yaw_budget_n
from usvdash.control.lqr import LqrController
from usvdash.trials.manoeuvre import calm_settings, heading_step


def test_nomoto_without_coupling_is_l_over_d_and_i_over_d() -> None:
    v = VehicleSettings()
    nm = nomoto(v, 1.5)
    i = v.izz_kg_m2 + v.added_mass_yaw_kg_m2
    assert nm.k_rad_s_n == pytest.approx(v.thruster_arm_m / v.yaw_drag_lin_n_m_s)
    assert nm.t_s == pytest.approx(i / v.yaw_drag_lin_n_m_s)


def test_coupling_makes_the_hull_unstable_above_the_critical_speed() -> None:
    v = VehicleSettings()
    u_crit = 1.7
    c = v.sway_drag_lin_n_s_m * v.yaw_drag_lin_n_m_s / (v.mass_kg * u_crit**2)
    v = v.model_copy(update={"yaw_sway_coupling_kg": c})
    assert nomoto(v, 1.5).t_s > 0 and nomoto(v, 1.5).k_rad_s_n > 0
    assert nomoto(v, 2.0).t_s < 0 and nomoto(v, 2.0).k_rad_s_n < 0
    assert nomoto(v, 2.0).inertia_n_s2_rad > 0  # J = T / K stays positive


@settings(max_examples=25, deadline=None)
@given(st.floats(0.5, 3.0), st.floats(0.5, 4.0), st.floats(0.5, 2.0), st.floats(0.0, 1.2))
def test_pid_places_a_triple_pole(f_m: float, f_i: float, f_t: float, kappa: float) -> None:
    """J s^3 + (D + kd) s^2 + kp s + ki has all three roots at -wn, for any boat of the family."""
    b = VehicleSettings()
    c_crit = b.sway_drag_lin_n_s_m * b.yaw_drag_lin_n_m_s / (b.mass_kg * f_m * 1.5**2)
    v = b.model_copy(update={"mass_kg": b.mass_kg * f_m, "izz_kg_m2": b.izz_kg_m2 * f_i,
                             "yaw_sway_coupling_kg": kappa * c_crit,
                             "thrusters": ThrusterSettings(min_n=-25 * f_t, max_n=50 * f_t)})
    g = pid_defaults(v, v.thrusters)
    nm = nomoto(v, v.cruise_speed_m_s)
    wn = heading_bandwidth_rad_s(v, v.thrusters)
    if 3.0 * nm.inertia_n_s2_rad * wn - nm.damping_n_s_rad < 0:
        return  # kd would be negative: clipped at 0, a plain PI (not the case in the family)
    roots = np.roots([nm.inertia_n_s2_rad, nm.damping_n_s_rad + g["kd_psi_n_s_rad"],
                      g["kp_psi_n_rad"], g["ki_psi_n_rad_s"]])
    np.testing.assert_allclose(roots.real, -wn, atol=2e-3 * max(1.0, wn) + 0.02 * wn)
    assert all(v > 0 for v in g.values())


def test_lqr_gains_follow_the_thruster_limits() -> None:
    """The cause in the issue: the LQR's K used to be the same whatever limits were given."""
    v = VehicleSettings()
    strong = v.model_copy(update={"thrusters": ThrusterSettings(min_n=-67.0, max_n=120.0)})
    k_ref = make_controller("lqr", vehicle=v).k  # type: ignore[attr-defined]
    k_strong = make_controller("lqr", vehicle=strong).k  # type: ignore[attr-defined]
    assert not np.allclose(k_ref, k_strong)
    ctrl = make_controller("lqr", vehicle=strong)
    assert isinstance(ctrl, LqrController)
    assert ctrl.gains.t1_max_n == 240.0
    assert ctrl.gains.t2_max_n == pytest.approx(yaw_budget_n(strong, strong.thrusters))


@pytest.mark.parametrize("name", ["pid", "smc", "lqr"])
def test_user_gains_override_derived_ones(name: str) -> None:
    heavy = VehicleSettings(izz_kg_m2=12.8, mass_kg=55.0)
    ctrl = make_controller(name, vehicle=heavy)
    assert isinstance(ctrl, BaseController)
    field, value = {"pid": ("kp_psi_n_rad", 33.0), "smc": ("lambda_1_s", 0.7),
                    "lqr": ("u0_m_s", 0.9)}[name]
    custom = make_controller(name, vehicle=heavy, **{field: value})  # type: ignore[arg-type]
    assert isinstance(custom, BaseController)
    assert getattr(custom.gains, field) == value
    for key, derived in ctrl.derived_gains.items():
        assert getattr(ctrl.gains, key) == pytest.approx(derived)


def foreign_boat(asymmetry: float) -> VehicleSettings:
    """The issue's boat: ~55 kg, yaw inertia x4, thrust -67..+120 N, unstable above ~1.7 m/s."""
    b = VehicleSettings()
    mass = 55.0
    c = b.sway_drag_lin_n_s_m * b.yaw_drag_lin_n_m_s / (mass * 1.7**2)
    return b.model_copy(update={
        "mass_kg": mass, "added_mass_surge_kg": 1.1 * mass, "izz_kg_m2": 4 * b.izz_kg_m2,
        "added_mass_yaw_kg_m2": 4 * b.added_mass_yaw_kg_m2, "yaw_sway_coupling_kg": c,
        "cruise_speed_m_s": 2.0,
        "thrusters": ThrusterSettings(min_n=-67.0, max_n=120.0, asymmetry=asymmetry)})


@pytest.mark.parametrize("asymmetry", [0.1, -0.1])
@pytest.mark.parametrize("name", ["pid", "smc", "lqr"])
def test_foreign_boat_heading_step_settles_without_steady_error(name: str, asymmetry: float) -> None:
    """30 deg at 2 m/s in a 0.3 m/s current, +-10% thrust mismatch, derived gains."""
    true = foreign_boat(asymmetry)
    model = true.model_copy(update={"thrusters": true.thrusters.model_copy(update={"asymmetry": 0.0})})
    r = heading_step(calm_settings(true, model, (0.0, 0.3)), name)
    assert r.ok, f"{name}: settling {r.settling_s:.1f} s, overshoot {r.overshoot_pct:.1f}%"
    assert abs(r.final_error_rad) < math.radians(0.3)


@given(st.floats(-3.0, 3.0), st.floats(0.1, 30.0))
def test_conditional_integration_never_holds_at_a_steady_offset(e: float, tau_s: float) -> None:
    """e' = 0 (a constant disturbance, however large): the integrator always runs."""
    from usvdash.control.base import decaying

    assert not decaying(e, 0.0, tau_s)
    assert not decaying(e, e, tau_s)  # a growing error is never held either


@pytest.mark.parametrize("index", [38, 180])
def test_smc_surface_integral_holds_while_reaching(index: int) -> None:
    """Family boats 38 and 180 (4-6 rad/s^2 of yaw budget, agile): the surface integral charged
    at ``phi`` per second through a step's reaching phase and the heading overshot 12-13 %;
    integrated only inside the boundary layer, the step passes (<= 10 %, settled within 15 s)."""
    from usvdash.trials.family import model_of, sample_boat

    boat = sample_boat(index, 0)
    settings_ = calm_settings(boat.vehicle, model_of(boat), boat.current_m_s, seed=index)
    r = heading_step(settings_, "smc", seed=index)
    assert r.ok, f"settling {r.settling_s:.1f} s, overshoot {r.overshoot_pct:.1f}%"
