"""Identification: least squares on noise-free model data recovers the parameters exactly, and
the simulator's zig-zag + speed step (sensor noise on) recovers a family boat within 10%."""

from __future__ import annotations

import numpy as np
import pytest

from usvdash.config import VehicleSettings
from usvdash.identify.fit import _simulate_surge, _simulate_yaw, fit_surge, fit_yaw
from usvdash.identify.model import identified_vehicle, true_parameters
from usvdash.identify.run import identify_in_sim
from usvdash.trials.family import sample_boat
from usvdash.trials.manoeuvre import calm_settings


def test_surge_fit_recovers_model_data() -> None:
    t = np.arange(0.0, 60.0, 0.02)
    t1 = np.where(t < 20, 25.0, np.where(t < 40, 70.0, 45.0))
    u = _simulate_surge(np.array([42.0, 16.7, 5.6]), t, t1, 0.0)
    fit = fit_surge(t, t1, u + np.random.default_rng(0).normal(0, 0.01, t.size))
    assert fit.m_kg.value == pytest.approx(42.0, rel=0.02)
    assert fit.d1_n_s_m.value == pytest.approx(16.7, rel=0.05)
    assert fit.d2_n_s2_m2.value == pytest.approx(5.6, rel=0.05)
    assert 0 < fit.d1_n_s_m.ci95 < 2.0


def test_yaw_fit_recovers_model_data_and_asymmetry() -> None:
    t = np.arange(0.0, 40.0, 0.02)
    t2 = 20.0 * np.sign(np.sin(2 * np.pi * t / 8.0))
    t1 = np.full(t.size, 40.0)
    b, alpha, beta, a = 0.034, 0.73, 7.3, 0.05
    r = _simulate_yaw(np.array([b, alpha, beta, a]), t, t1, t2, 0.0)
    fit = fit_yaw([(t, t1, t2, r + np.random.default_rng(1).normal(0, 0.002, t.size))])
    assert fit.k_rad_s_n.value == pytest.approx(b / alpha, rel=0.05)
    assert fit.t_s.value == pytest.approx(1 / alpha, rel=0.05)
    assert fit.asymmetry.value == pytest.approx(a, abs=0.01)


def test_simulated_boat_is_identified_within_ten_percent() -> None:
    """Family boat 1 of seed 0 (a stable hull), sensor noise on, one zig-zag and one step."""
    boat = sample_boat(1, 0)
    prior = VehicleSettings(thrusters=boat.vehicle.thrusters.model_copy(update={"asymmetry": 0.0}),
                            cruise_speed_m_s=boat.vehicle.cruise_speed_m_s)
    fit, _ = identify_in_sim(calm_settings(boat.vehicle, prior, boat.current_m_s))
    true = true_parameters(boat.vehicle, fit.speed_m_s)
    got = {"d1_n_s_m": fit.surge.d1_n_s_m.value, "d2_n_s2_m2": fit.surge.d2_n_s2_m2.value,
           "k_rad_s_n": fit.yaw.k_rad_s_n.value, "t_s": fit.yaw.t_s.value}
    for name, value in got.items():
        assert value == pytest.approx(true[name], rel=0.10), name
    assert fit.yaw.asymmetry.value == pytest.approx(boat.vehicle.thrusters.asymmetry, abs=0.01)
    v = identified_vehicle(fit, prior)
    assert v.surge_drag_lin_n_s_m == pytest.approx(fit.surge.d1_n_s_m.value)


def test_identify_command_writes_loadable_settings(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from usvdash.cli import main
    from usvdash.config import load_settings

    out = tmp_path / "ident"
    assert main(["identify", "--vehicles", "family:5:0", "--boat", "1", "--out", str(out)]) == 0
    s = load_settings(out / "identified.yaml")
    true = sample_boat(1, 0).vehicle
    assert s.vehicle.surge_drag_lin_n_s_m == pytest.approx(true.surge_drag_lin_n_s_m, rel=0.1)
    assert set(s.control.gains) == {"pid", "smc", "lqr"}
    assert (out / "fit.png").stat().st_size > 0 and (out / "fit.json").is_file()


def test_identify_command_refuses_half_a_log_pair(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from usvdash.cli import main

    assert main(["identify", "--log-step", str(tmp_path / "a.csv"), "--out", str(tmp_path)]) == 2


def test_sway_yaw_fit_recovers_model_data() -> None:
    """Noise-free second-order model data (a coupled, stable hull), 0.002 rad/s gyro noise added."""
    from usvdash.identify.fit import Estimate, YawFit
    from usvdash.identify.swayyaw import fit_sway_yaw, simulate

    t = np.arange(0.0, 60.0, 0.02)
    t2 = 20.0 * np.sign(np.sin(2 * np.pi * t / 9.0))
    t1, u = np.full(t.size, 40.0), np.full(t.size, 1.5)
    p = np.array([0.034, 1.5, 0.73, 0.6, 7.3, 0.03])  # b, a11, a22, g, beta, a
    r = simulate(p, (t, t1, t2, np.zeros(t.size), u), 1.5)
    seg = (t, t1, t2, r + np.random.default_rng(2).normal(0, 0.002, t.size), u)
    first = YawFit(Estimate(0.05, 0), Estimate(1.5, 0), Estimate(5.0, 0), Estimate(0.0, 0), 0.0)
    fit = fit_sway_yaw([seg], 1.5, first)
    got = [fit.b_rad_s2_n.value, fit.a11_1_s.value, fit.a22_1_s.value, fit.g_1_s2.value,
           fit.beta_1_rad.value]
    assert got == pytest.approx(list(p[:5]), rel=0.05)
    assert fit.asymmetry.value == pytest.approx(0.03, abs=0.005)
    det = p[1] * p[2] - p[3]
    assert fit.k_rad_s_n == pytest.approx(p[0] * p[1] / det, rel=0.05)


def test_coupled_hull_needs_the_second_order_model() -> None:
    """Family boat 7 (sway-yaw coupled): the first-order fit misses K and T by ~40%, the
    second-order one finds every parameter and K, T within 10% (sensor noise on)."""
    boat = sample_boat(7, 0)
    prior = VehicleSettings(thrusters=boat.vehicle.thrusters.model_copy(update={"asymmetry": 0.0}),
                            cruise_speed_m_s=boat.vehicle.cruise_speed_m_s)
    fit, _ = identify_in_sim(calm_settings(boat.vehicle, prior, boat.current_m_s, seed=7), seed=7)
    true = true_parameters(boat.vehicle, fit.speed_m_s)
    assert fit.yaw.k_rad_s_n.value < 0.8 * true["k_rad_s_n"]
    sy = fit.sway_yaw
    assert sy is not None
    got = {"b_rad_s2_n": sy.b_rad_s2_n.value, "a11_1_s": sy.a11_1_s.value,
           "a22_1_s": sy.a22_1_s.value, "g_1_s2": sy.g_1_s2.value,
           "beta_1_rad": sy.beta_1_rad.value, "k_rad_s_n": sy.k_rad_s_n, "t_s": sy.t_s}
    for name, value in got.items():
        assert value == pytest.approx(true[name], rel=0.10), name
    from usvdash.control.design import nomoto

    v = identified_vehicle(fit, prior)
    assert nomoto(v, fit.speed_m_s).k_rad_s_n == pytest.approx(sy.k_rad_s_n, rel=1e-6)
