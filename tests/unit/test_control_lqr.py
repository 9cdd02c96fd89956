"""LQR gain: the Riccati solution equals python-control's lqr; the closed loop is stable."""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
import pytest

from usvdash.config import VehicleSettings
from usvdash.control import make_controller
from usvdash.control.lqr import LqrController, LqrGains, design_matrices, lqr_gain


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
