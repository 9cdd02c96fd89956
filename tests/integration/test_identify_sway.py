"""Identification with the DVL's measured sway: the simulated DVL gives it, the fit with it
recovers the sway-yaw model (and so the Nomoto K and T), and a log without it still fits."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from usvdash.config import DvlSettings, VehicleSettings
from usvdash.identify.fit import Estimate, YawFit
from usvdash.identify.model import identified_vehicle, true_parameters
from usvdash.identify.run import identify_in_sim, identify_series, read_log
from usvdash.identify.swaymeasured import SwaySegment, fit_measured, simulate_coupled
from usvdash.sim.sensors import Dvl
from usvdash.trials.family import sample_boat
from usvdash.trials.manoeuvre import calm_settings
from usvdash.types import VehicleState


def test_dvl_measures_sway_through_the_water_and_keeps_the_surge_draws() -> None:
    usv = VehicleState(x_m=0.0, y_m=0.0, psi_rad=0.3, u_m_s=1.5, v_m_s=-0.2)
    dvl = Dvl(DvlSettings(noise_m_s=0.01), np.random.default_rng(5))
    reference = np.random.default_rng(5)  # the surge noise is the same draw as without the sway
    current = (0.3, -0.1)
    sway = []
    for _ in range(400):
        r = dvl.read(usv, current)
        noise = 0.01 * float(reference.standard_normal())
        along = current[0] * math.cos(0.3) + current[1] * math.sin(0.3)
        assert r.u_water_m_s == pytest.approx(1.5 + noise, abs=1e-12)
        assert r.u_m_s == pytest.approx(1.5 + along + noise, abs=1e-12)
        assert r.v_water_m_s is not None
        sway.append(r.v_water_m_s)
    assert np.mean(sway) == pytest.approx(-0.2, abs=0.003)  # through the water: no current in it
    assert np.std(sway) == pytest.approx(0.01, rel=0.15)


def _model_data(p: np.ndarray, speed: float, seed: int) -> list[SwaySegment]:
    """A zig-zag-like and a steady segment of the coupled model, gyro and DVL noise added."""
    rng = np.random.default_rng(seed)
    segs: list[SwaySegment] = []
    for period, t2_amp in ((9.0, 12.0), (1e9, 0.0)):
        t = np.arange(0.0, 50.0, 0.02)
        t2 = t2_amp * np.sign(np.sin(2 * np.pi * t / period)) if t2_amp else np.zeros(t.size)
        t1 = np.full(t.size, 40.0)
        u = np.full(t.size, speed)
        v, r = simulate_coupled(p, (t, t1, t2, t, u, t), 0.0, 0.0)
        segs.append((t, t1, t2, r + rng.normal(0, 0.002, t.size), u + rng.normal(0, 0.01, t.size),
                     v + rng.normal(0, 0.01, t.size)))
    return segs


def test_fit_with_sway_recovers_a_coupled_model_and_its_nomoto_k_t() -> None:
    # a11, kv, e, b, a22, h, beta, a, delay: a stable hull at 60 % of the coupling limit.
    a11, e, a22, speed = 0.8, 0.4, 0.73, 1.5
    h = 0.6 * a11 * a22 / (e * speed**2)
    p = np.array([a11, 0.6, e, 0.034, a22, h, 7.3, 0.05, 0.0])
    first = YawFit(Estimate(0.05, 0), Estimate(1.5, 0), Estimate(5.0, 0), Estimate(0.0, 0), 0.0)
    fit = fit_measured(_model_data(p, speed, 3), speed, first)
    assert fit.sway is not None
    assert fit.a11_1_s.value == pytest.approx(a11, rel=0.03)
    assert fit.a22_1_s.value == pytest.approx(a22, rel=0.03)
    assert fit.sway.mass_ratio.value == pytest.approx(e, rel=0.03)
    assert fit.asymmetry.value == pytest.approx(0.05, abs=0.005)
    g = e * h * speed**2
    det = a11 * a22 - g
    assert fit.g_1_s2.value == pytest.approx(g, rel=0.03)
    assert fit.k_rad_s_n == pytest.approx(0.034 * a11 / det, rel=0.05)
    assert fit.t_s == pytest.approx((a11 + a22) / det - 1 / a11, rel=0.05)


def test_simulated_unstable_leaning_boat_with_sway_is_identified_within_ten_percent() -> None:
    """Family boat 0 (coupling 0.88 of the critical value), sensor noise on, one zig-zag and one
    speed step: d1, d2, K and T within 10 % (from r alone K and T were 20-30 % off)."""
    boat = sample_boat(0, 0)
    prior = VehicleSettings(thrusters=boat.vehicle.thrusters.model_copy(update={"asymmetry": 0.0}),
                            cruise_speed_m_s=boat.vehicle.cruise_speed_m_s)
    fit, raw = identify_in_sim(calm_settings(boat.vehicle, prior, boat.current_m_s, seed=0), seed=0)
    assert np.all(np.isfinite(raw["zigzag"]["v_water"]))
    sy = fit.sway_yaw
    assert sy is not None and sy.sway is not None
    true = true_parameters(boat.vehicle, fit.speed_m_s)
    got = {"d1_n_s_m": fit.surge.d1_n_s_m.value, "d2_n_s2_m2": fit.surge.d2_n_s2_m2.value,
           "k_rad_s_n": sy.k_rad_s_n, "t_s": sy.t_s}
    for name, value in got.items():
        assert value == pytest.approx(true[name], rel=0.10), name
    from usvdash.control.design import nomoto

    v = identified_vehicle(fit, prior)
    assert nomoto(v, fit.speed_m_s).k_rad_s_n == pytest.approx(sy.k_rad_s_n, rel=1e-6)


def _write_log(path: Path, d: dict[str, np.ndarray], sway: bool) -> None:
    cols = ["t_s", "psi_rad", "r_rad_s", "u_m_s", "u_water_m_s", "thrust_left_n", "thrust_right_n"]
    keys = ["t", "psi", "r", "u", "u_water", "left", "right"]
    if sway:
        cols.append("sway_water_m_s")
        keys.append("v_water")
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for k in range(d["t"].size):
            w.writerow([repr(float(d[key][k])) for key in keys])


def test_logs_with_and_without_the_sway_column_both_fit(tmp_path: Path) -> None:
    boat = sample_boat(7, 0)
    prior = VehicleSettings(thrusters=boat.vehicle.thrusters.model_copy(update={"asymmetry": 0.0}),
                            cruise_speed_m_s=boat.vehicle.cruise_speed_m_s)
    _, raw = identify_in_sim(calm_settings(boat.vehicle, prior, boat.current_m_s, seed=7), seed=7)
    lag = prior.thrusters.lag_s
    fits = {}
    for sway in (False, True):
        paths = []
        for name in ("speed_step", "zigzag"):
            p = tmp_path / f"{name}_{sway}.csv"
            _write_log(p, raw[name], sway)
            paths.append(p)
        step, zz = read_log(paths[0]), read_log(paths[1])
        assert np.all(np.isfinite(zz["v_water"])) == sway
        fits[sway] = identify_series(step, zz, lag)
    without, with_sway = fits[False].sway_yaw, fits[True].sway_yaw
    assert without is not None and without.sway is None
    assert with_sway is not None and with_sway.sway is not None
    true = true_parameters(boat.vehicle, fits[True].speed_m_s)
    assert with_sway.k_rad_s_n == pytest.approx(true["k_rad_s_n"], rel=0.10)
    assert with_sway.t_s == pytest.approx(true["t_s"], rel=0.10)
    assert fits[False].surge.d1_n_s_m.value == pytest.approx(true["d1_n_s_m"], rel=0.10)


def test_gentle_zigzag_finds_k_and_t_near_the_stability_limit() -> None:
    """Family boat 52 (coupling 0.95 of the critical value, sensor noise on): ``K`` and ``T`` are
    ``b a11 / det`` and ``~ 1 / det`` with ``det`` 5 % of ``a11 a22``, so they need ``det`` to a
    fraction of a percent. With the 10/10 alone (its turns dominated by the ``|r| r`` drag) ``a22``
    was 1 % off and ``K``, ``T`` 27-29 %; the gentle zig-zag (``max_n / 10``, +-5 deg) added to
    the fit shows the linear yaw damping: within 10 %."""
    boat = sample_boat(52, 0)
    prior = VehicleSettings(thrusters=boat.vehicle.thrusters.model_copy(update={"asymmetry": 0.0}),
                            cruise_speed_m_s=boat.vehicle.cruise_speed_m_s)
    fit, raw = identify_in_sim(calm_settings(boat.vehicle, prior, boat.current_m_s, seed=52), seed=52)
    assert "gentle_zigzag" in raw
    sy = fit.sway_yaw
    assert sy is not None and sy.sway is not None
    true = true_parameters(boat.vehicle, fit.speed_m_s)
    assert sy.k_rad_s_n == pytest.approx(true["k_rad_s_n"], rel=0.10)
    assert sy.t_s == pytest.approx(true["t_s"], rel=0.10)
