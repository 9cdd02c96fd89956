"""LQR gain: the Riccati solution equals python-control's lqr; the closed loop is stable; the
derived weights place the heading poles on any boat, and a heading step settles under a thrust
mismatch on a small and a large boat (in the simulator's dynamics)."""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.config import ThrusterSettings, VehicleSettings
from usvdash.control import make_controller
from usvdash.control.design import heading_bandwidth_rad_s, nomoto
from usvdash.control.lqr import LqrController, LqrGains, design_matrices, lqr_gain
from usvdash.trials.manoeuvre import calm_settings, heading_step


def make_lqr(**params: Any) -> LqrController:
    ctrl = make_controller("lqr", **params)
    assert isinstance(ctrl, LqrController)
    return ctrl


@pytest.mark.parametrize("gains", [LqrGains(), LqrGains(psi_max_rad=0.3, u0_m_s=0.5, t2_max_n=40.0)])
def test_gain_equals_python_control_lqr(gains: LqrGains) -> None:
    ctrl = make_lqr(**{k: v for k, v in gains.__dict__.items() if math.isfinite(v)})  # zones: off
    a, b, q, r = design_matrices(ctrl.plant, ctrl.gains)
    k_ref, _, _ = control.lqr(a, b, q, r)
    np.testing.assert_allclose(ctrl.k, k_ref, rtol=1e-8, atol=1e-8 * np.abs(k_ref).max())
    np.testing.assert_allclose(lqr_gain(a, b, q, r), k_ref, rtol=1e-8, atol=1e-8 * np.abs(k_ref).max())


def test_gain_equals_python_control_integral_action_form() -> None:
    """The same K from python-control's own augmentation (``integral_action=C``)."""
    ctrl = make_lqr()
    a, b, q, r = design_matrices(ctrl.plant, ctrl.gains)
    sys = control.ss(a[:3, :3], b[:3], np.eye(3), np.zeros((3, 2)))
    k_ref, _, _ = control.lqr(sys, q, r, integral_action=a[3:, :3])
    np.testing.assert_allclose(ctrl.k, k_ref, rtol=1e-8, atol=1e-8 * np.abs(k_ref).max())


def test_closed_loop_poles_stable_and_plant_matches_settings() -> None:
    v = VehicleSettings(mass_kg=30.0)
    ctrl = make_lqr(vehicle=v)
    a, b, _, _ = design_matrices(ctrl.plant, ctrl.gains)
    assert b[0, 0] == pytest.approx(1.0 / (30.0 + v.added_mass_surge_kg))
    assert np.all(np.linalg.eigvals(a - b @ ctrl.k).real < -0.1)


def test_integrators_have_the_sign_the_anti_windup_assumes() -> None:
    k = make_lqr().k
    assert k[0, 3] > 0 and k[1, 4] > 0


def _scaled(base: VehicleSettings, f_l: float, f_m: float, f_t: float) -> VehicleSettings:
    """``base`` ``f_l`` times as long, ``f_m`` times as heavy (yaw inertia ``f_m f_l^2``), drag
    growing with the wetted area (``f_l^2``; yaw ``f_l^4``, quadratic yaw ``f_l^5``), thrust
    ``f_t`` times as strong, the arm ``f_l`` times as long."""
    f_a, f_i = f_l**2, f_m * f_l**2
    t = base.thrusters
    return VehicleSettings.model_validate(base.model_copy(update={
        "length_m": base.length_m * f_l, "beam_m": base.beam_m * f_l, "mass_kg": base.mass_kg * f_m,
        "added_mass_surge_kg": base.added_mass_surge_kg * f_m,
        "added_mass_sway_kg": base.added_mass_sway_kg * f_m, "izz_kg_m2": base.izz_kg_m2 * f_i,
        "added_mass_yaw_kg_m2": base.added_mass_yaw_kg_m2 * f_i,
        "thruster_arm_m": base.thruster_arm_m * f_l,
        "surge_drag_lin_n_s_m": base.surge_drag_lin_n_s_m * f_a,
        "surge_drag_quad_n_s2_m2": base.surge_drag_quad_n_s2_m2 * f_a,
        "sway_drag_lin_n_s_m": base.sway_drag_lin_n_s_m * f_a,
        "sway_drag_quad_n_s2_m2": base.sway_drag_quad_n_s2_m2 * f_a,
        "yaw_drag_lin_n_m_s": base.yaw_drag_lin_n_m_s * f_a * f_l**2,
        "yaw_drag_quad_n_m_s2": base.yaw_drag_quad_n_m_s2 * f_a * f_l**3,
        "yaw_sway_coupling_kg": base.yaw_sway_coupling_kg * f_a * f_l,
        "windage_front_m2": base.windage_front_m2 * f_a, "windage_side_m2": base.windage_side_m2 * f_a,
        "thrusters": t.model_copy(update={"min_n": t.min_n * f_t, "max_n": t.max_n * f_t}),
    }).model_dump())


def catamaran() -> VehicleSettings:
    """A 2 m, 55 kg catamaran in the manner of Fossen's Otter (its own added mass, drag, arm and
    thrust limits, -70..+120 N), sway-yaw coupling at 0.8 of the critical value at 1.95 m/s."""
    m, u, d_v, d_r = 55.0, 1.95, 20.0, 37.0
    return VehicleSettings(
        length_m=2.0, beam_m=1.08, mass_kg=m, izz_kg_m2=13.75, thruster_arm_m=0.395,
        added_mass_surge_kg=5.5, added_mass_sway_kg=82.5, added_mass_yaw_kg_m2=23.4,
        surge_drag_lin_n_s_m=77.5, surge_drag_quad_n_s2_m2=0.0, sway_drag_lin_n_s_m=d_v,
        sway_drag_quad_n_s2_m2=100.0, yaw_drag_lin_n_m_s=d_r, yaw_drag_quad_n_m_s2=370.0,
        yaw_sway_coupling_kg=0.8 * d_v * d_r / (m * u * u), cruise_speed_m_s=u,
        thrusters=ThrusterSettings(min_n=-69.6, max_n=119.7, lag_s=0.1))


BOATS = {"reference (1.5 m, 20 kg)": VehicleSettings(), "catamaran (2 m, 55 kg)": catamaran(),
         "large (6 m, 165 kg, 9x thrust)": _scaled(catamaran(), 3.0, 3.0, 9.0)}


@pytest.mark.parametrize("asymmetry", [0.1, -0.1])
@pytest.mark.parametrize("boat", list(BOATS))
def test_heading_step_settles_under_thrust_mismatch_on_small_and_large_boats(
        boat: str, asymmetry: float) -> None:
    """30 deg at cruise in a 0.3 m/s cross current, in the simulator's dynamics (thruster lag,
    sway, quadratic drag, sensor noise), derived gains, +-10 % thrust mismatch the model does not
    know: overshoot <= 10 %, 2 % settling <= 12 s. With the fixed Bryson maxima the large boat
    took 18-25 s or never settled, the catamaran 14 s."""
    model = BOATS[boat]
    true = model.model_copy(update={"thrusters": model.thrusters.model_copy(update={"asymmetry": asymmetry})})
    r = heading_step(calm_settings(true, model, (0.0, 0.3)), "lqr")
    assert r.overshoot_pct <= 10.0 and r.settling_s <= 12.0, (
        f"settling {r.settling_s:.1f} s, overshoot {r.overshoot_pct:.1f} %")
    assert abs(r.final_error_rad) < math.radians(0.3)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.5, 3.0), st.floats(0.5, 4.0), st.floats(0.5, 2.0), st.floats(0.0, 1.2))
def test_weights_place_the_heading_poles_at_the_pid_bandwidth(
        f_m: float, f_i: float, f_t: float, kappa: float) -> None:
    """The derived maxima make the Riccati gain put the heading loop (psi, r, z_psi) at a triple
    pole ``-wn`` (``usvdash.control.design.lqr_defaults``), whatever the boat."""
    b = VehicleSettings()
    c_crit = b.sway_drag_lin_n_s_m * b.yaw_drag_lin_n_m_s / (b.mass_kg * f_m * 1.5**2)
    v = b.model_copy(update={"mass_kg": b.mass_kg * f_m, "izz_kg_m2": b.izz_kg_m2 * f_i,
                             "yaw_sway_coupling_kg": kappa * c_crit,
                             "thrusters": ThrusterSettings(min_n=-25 * f_t, max_n=50 * f_t)})
    nm = nomoto(v, v.cruise_speed_m_s)
    wn = heading_bandwidth_rad_s(v, v.thrusters)
    if 3.0 * (nm.inertia_n_s2_rad * wn) ** 2 < nm.damping_n_s_rad**2:
        return  # a heavily damped hull: q_r is floored, the poles differ (not in the family)
    ctrl = make_lqr(vehicle=v)
    a, b_in, _, _ = design_matrices(ctrl.plant, ctrl.gains)
    yaw = [1, 2, 4]
    poles = np.linalg.eigvals((a - b_in @ ctrl.k)[np.ix_(yaw, yaw)])
    np.testing.assert_allclose(np.sort(poles.real), -wn, atol=0.02 * wn)
    assert np.all(np.abs(poles.imag) < 0.05 * wn)
