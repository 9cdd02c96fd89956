"""Waves, wind and gusts, presets, runtime environment changes, target scenarios."""

from __future__ import annotations

import json
import math
import typing
from typing import Any

import numpy as np
import pytest

from usvdash.config import ScenarioName, SimSettings, VehicleSettings, WindSettings
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.sim import PRESETS, SCENARIOS, SEA_STATES, VISIBILITIES, World, apply_preset
from usvdash.sim.waves import WaveField, pm_spectrum
from usvdash.sim.wind import Gusts, WindModel
from usvdash.types import Thrust


def test_public_tables() -> None:
    assert {"calm", "moderate", "storm", "fog", "rough"} <= set(PRESETS)
    assert set(SCENARIOS) == {"line", "triangle", "circle", "waypoints", "evasive", "gap", "slalom", "pier",
                              "crossing-starboard", "crossing-port", "head-on", "overtaking", "overtaken",
                              "keep-in"}
    assert set(SCENARIOS) == set(typing.get_args(ScenarioName))
    assert set(SEA_STATES) == {"calm", "moderate", "rough"}
    assert set(VISIBILITIES) == {"clear", "haze", "fog", "dust"}
    assert (SEA_STATES["moderate"].gain, SEA_STATES["moderate"].period_s) == (0.5, 5.0)


def test_pm_components_follow_the_spectrum() -> None:
    field = WaveField(0.5, 5.0, 0.0, (0.0, 0.0, 0.0))
    wp = 2 * math.pi / 5.0
    amp, _, _, w, _, k = field.components[1]
    assert w == pytest.approx(wp) and k == pytest.approx(wp * wp / 9.81)
    dw = wp * (1.1**0.5 - 1.1**-0.5)
    assert amp == pytest.approx(0.5 * math.sqrt(2 * pm_spectrum(wp, wp) * dw))
    # Slope returned is the gradient of the elevation.
    e0, sx, sy = field.elevation_slope(3.0, 4.0, 1.0)
    h = 1e-5
    assert sx == pytest.approx((field.elevation_slope(3.0 + h, 4.0, 1.0)[0] - e0) / h, rel=1e-3)
    assert sy == pytest.approx((field.elevation_slope(3.0, 4.0 + h, 1.0)[0] - e0) / h, rel=1e-3, abs=1e-9)


def _attitude_std_deg(preset: str, severity: float | None = None) -> float:
    s = apply_preset(SimSettings(), preset)
    world = World(s, seed=1)
    if severity is not None:
        world.set_environment(severity=severity)
    rolls = []
    for _ in range(200):
        world.step(Thrust(15, 15), 0.1)
        rolls.append(max(abs(world.usv.roll_rad), abs(world.usv.pitch_rad)))
    return math.degrees(float(np.std(rolls) + np.mean(rolls)))


def test_moderate_sea_tilts_a_little_and_severity_scales_it() -> None:
    moderate = _attitude_std_deg("moderate")
    assert 0.1 < moderate < 3.0  # MBZIRC state 2 on a small boat: a degree or two
    assert _attitude_std_deg("moderate", severity=3.0) == pytest.approx(3 * moderate, rel=0.15)
    assert _attitude_std_deg("calm") < moderate < _attitude_std_deg("rough")


def test_paper_wind_gives_about_five_newtons_of_side_force() -> None:
    wind = WindModel(WindSettings(mean_m_s=(1.5, -5.0, 0.0)), VehicleSettings(), np.random.default_rng(0))
    x_n, y_n, _ = wind.force_body(0.0, 0.0, 0.0)
    assert 4.0 < abs(y_n) < 6.5 and y_n < 0  # blows toward -y (starboard when heading east)
    assert x_n > 0


def test_gusts_are_gauss_markov_with_the_set_sigma() -> None:
    gusts = Gusts(1.5, 2.0, np.random.default_rng(4))
    samples = []
    for _ in range(60000):
        gusts.step(0.05)
        samples.append(gusts.gx)
    xs = np.asarray(samples)
    assert np.std(xs) == pytest.approx(1.5, rel=0.2)
    lag = int(2.0 / 0.05)  # autocorrelation at one time constant is 1/e
    rho = np.corrcoef(xs[:-lag], xs[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1), abs=0.12)


def test_storm_preset_is_the_papers_test() -> None:
    s = apply_preset(SimSettings(), "storm")
    assert (s.sea.gain, s.sea.period_s) == (0.5, 5.0)
    assert s.wind.mean_m_s == (1.5, -5.0, 0.0)
    assert s.visibility.kind == "dust"
    with pytest.raises(UnknownNameError, match="preset 'hurricane' unknown; choose one of: calm, fog"):
        apply_preset(SimSettings(), "hurricane")


def test_set_environment_changes_and_reports() -> None:
    world = World(SimSettings())
    world.set_environment(sea_state="rough", wind_m_s=4.0, gust_sigma_m_s=1.0, visibility="fog",
                          visibility_m=120.0, severity=2.5)
    env = world.environment()
    json.dumps(env)
    assert env["sea_state"] == "rough" and env["visibility"] == "fog" and env["visibility_m"] == 120.0
    assert env["wind_m_s"] == pytest.approx(4.0) and env["gust_sigma_m_s"] == 1.0 and env["severity"] == 2.5
    world.set_environment(wind_m_s=(3.0, 4.0))
    assert world.environment()["wind_m_s"] == pytest.approx(5.0)
    world.set_environment(visibility="dust")  # back to the kind's default visibility
    assert world.environment()["visibility_m"] == VISIBILITIES["dust"].visibility_m
    world.reset()
    assert world.environment()["sea_state"] == "rough"  # runtime changes survive a reset


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"sea_state": "choppy"}, "sea state 'choppy' unknown; choose one of: calm, moderate, rough"),
    ({"visibility": "murk"}, "visibility 'murk' unknown; choose one of: clear, dust, fog, haze"),
    ({"visibility_m": -5.0}, "visibility_m must be in 1..100000 m, got -5.0"),
    ({"wind_m_s": -1.0}, r"wind_m_s must be a speed in \[0, 40\]"),
    ({"wind_m_s": (1.0,)}, "wind_m_s vector must be"),
    ({"gust_sigma_m_s": float("inf")}, "gust_sigma_m_s must be in"),
    ({"severity": 11.0}, r"severity must be in \[0, 10\], got 11.0"),
])
def test_set_environment_rejects_bad_values(kwargs: dict[str, Any], match: str) -> None:
    world = World(SimSettings())
    before = world.environment()
    with pytest.raises(ConfigError, match=match):
        world.set_environment(**kwargs)
    assert world.environment() == before  # nothing half-applied


def _run_target(scenario: str, seconds: float, **target: Any) -> list[tuple[float, float]]:
    s = SimSettings.model_validate({"target": {"scenario": scenario, **target}})
    world = World(s, seed=5)
    path = []
    for _ in range(int(seconds)):
        world.step(Thrust.zero(), 1.0)
        path.append((world.target.x_m, world.target.y_m))
    return path


def test_target_scenarios_follow_their_paths() -> None:
    line = _run_target("line", 10)
    assert all(abs(y) < 1e-9 for _, y in line) and line[-1][0] == pytest.approx(15.0 + 8.0, abs=0.1)
    circle = np.array(_run_target("circle", 100, circle_radius_m=10.0))
    pts = circle[-60:]  # least-squares circle: x^2 + y^2 = 2 a x + 2 b y + c
    (a, b, c), *_ = np.linalg.lstsq(np.c_[2 * pts, np.ones(len(pts))], (pts**2).sum(axis=1), rcond=None)
    radius = math.sqrt(c + a * a + b * b)
    assert radius == pytest.approx(10.0, rel=0.1)
    assert np.max(np.abs(np.linalg.norm(pts - (a, b), axis=1) - radius)) < 0.3
    tri = np.array(_run_target("triangle", 120))
    assert tri[:, 1].max() > 12.0 and tri[:, 1].min() > -1.0  # the triangle's apex is north
    wp = np.array(_run_target("waypoints", 60, waypoints_m=[(20.0, 10.0), (30.0, -5.0)]))
    assert np.min(np.linalg.norm(wp - (20.0, 10.0), axis=1)) < 2.5
    ev1, ev2 = _run_target("evasive", 30), _run_target("evasive", 30)
    assert ev1 == ev2  # seeded


def test_waypoints_scenario_needs_points() -> None:
    s = SimSettings.model_validate({"target": {"scenario": "waypoints"}})
    with pytest.raises(ConfigError, match="sim.target.waypoints_m needs at least 2 points"):
        World(s)
