"""Vehicle dynamics: steady speed, turn direction, thruster limits, RK4 accuracy, current."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from usvdash.config import SimSettings, ThrusterSettings, VehicleSettings
from usvdash.sim import World
from usvdash.sim.dynamics import HullParams, ThrusterModel, derivative, rk4_step
from usvdash.types import Thrust


def calm_settings(**sea: Any) -> SimSettings:
    return SimSettings.model_validate({"sea": {"state": "calm", **sea}})


@pytest.mark.parametrize("per_side_n", [5.0, 20.0, 45.0])
def test_equal_thrust_settles_where_thrust_equals_drag(per_side_n: float) -> None:
    world = World(calm_settings())
    world.step(Thrust(per_side_n, per_side_n), 40.0)
    hull, v = world.hull, world.vehicle
    # Total drag: hull (linear + quadratic) plus the air drag of moving through still air.
    k_air = 0.5 * world.settings.wind.air_density_kg_m3 * v.wind_cx * v.windage_front_m2
    expected = brentq(lambda u: hull.surge_drag_n(u) + k_air * u * u - 2 * per_side_n, 0.0, 10.0)
    assert world.usv.u_m_s == pytest.approx(expected, rel=1e-3)
    assert abs(world.usv.r_rad_s) < 1e-9 and abs(world.usv.v_m_s) < 1e-9
    assert world.usv.y_m == pytest.approx(0.0, abs=1e-9)  # straight east


def test_without_windage_the_speed_is_the_hull_drag_root() -> None:
    s = SimSettings.model_validate({"sea": {"state": "calm"}, "vehicle": {"windage_front_m2": 0.0}})
    world = World(s)
    world.step(Thrust(20.0, 20.0), 40.0)
    expected = world.hull.steady_speed_m_s(40.0)
    assert world.hull.surge_drag_n(expected) == pytest.approx(40.0, rel=1e-9)
    assert world.usv.u_m_s == pytest.approx(expected, rel=1e-3)


def test_default_cruise_near_the_paper_speed() -> None:
    hull = HullParams.from_settings(VehicleSettings())
    assert 1.4 < hull.steady_speed_m_s(40.0) < 1.7  # 20 N a side: about the paper's 1.5 m/s


def test_right_thrust_above_left_turns_left() -> None:
    world = World(calm_settings())
    world.step(Thrust(10.0, 25.0), 5.0)
    usv = world.usv
    assert usv.r_rad_s > 0.1  # CCW, to port
    assert usv.psi_rad > 0.3
    assert usv.y_m > 0.0  # the bow swung north of east
    world2 = World(calm_settings())
    world2.step(Thrust(25.0, 10.0), 5.0)
    assert world2.usv.r_rad_s == pytest.approx(-usv.r_rad_s, rel=1e-9)


_command = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.floats(-200, 200)


@settings(max_examples=60, deadline=None)
@given(cmds=st.lists(st.tuples(_command, _command, st.floats(0.001, 0.5)), min_size=1, max_size=40),
       lag=st.floats(0.0, 0.5), deadband=st.floats(0.0, 3.0))
def test_applied_thrust_never_leaves_its_limits(
        cmds: list[tuple[float, float, float]], lag: float, deadband: float) -> None:
    model = ThrusterModel(ThrusterSettings(lag_s=lag, deadband_n=deadband))
    for left, right, dt in cmds:
        tl, tr = model.update(left, right, dt)
        assert model.min_n <= tl <= model.max_n and model.min_n <= tr <= model.max_n
        assert math.isfinite(tl) and math.isfinite(tr)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)), min_size=1, max_size=6))
def test_world_applied_thrust_within_limits(cmds: list[tuple[float, float]]) -> None:
    world = World(calm_settings())
    lim = world.vehicle.thrusters
    for left, right in cmds:
        world.step(Thrust(left, right), 0.05)
        applied = world.applied_thrust
        assert lim.min_n <= applied.left_n <= lim.max_n and lim.min_n <= applied.right_n <= lim.max_n
        assert world.usv.is_finite()


def test_deadband_and_lag() -> None:
    model = ThrusterModel(ThrusterSettings(lag_s=0.2, deadband_n=0.5))
    assert model.update(0.4, -0.4, 1.0) == (0.0, 0.0)
    model.reset()
    left, _ = model.update(30.0, 0.0, 0.2)  # one time constant
    assert left == pytest.approx(30.0 * (1 - math.exp(-1.0)), rel=1e-9)


def test_rk4_matches_a_tight_reference_solution() -> None:
    hull = HullParams.from_settings(VehicleSettings())
    s0 = (0.0, 0.0, 0.3, 0.5, 0.1, 0.0)
    ext, cur = (1.0, -2.0, 0.3), (0.1, 0.05)

    def f(_t: float, s: np.ndarray) -> tuple[float, ...]:
        return derivative(tuple(s), hull, 12.0, 30.0, ext, cur)

    ref = solve_ivp(f, (0.0, 5.0), s0, rtol=1e-11, atol=1e-12).y[:, -1]
    s = s0
    for _ in range(500):
        s = rk4_step(s, 0.01, hull, 12.0, 30.0, ext, cur)
    np.testing.assert_allclose(s, ref, atol=1e-7)


def test_current_carries_the_boat() -> None:
    world = World(calm_settings(current_m_s=(0.3, -0.2)))
    world.step(Thrust.zero(), 10.0)
    assert world.usv.x_m == pytest.approx(3.0, abs=1e-6)
    assert world.usv.y_m == pytest.approx(-2.0, abs=1e-6)
    assert world.dvl().u_m_s == pytest.approx(0.3, abs=0.06)  # over ground, along the bow


def test_step_rejects_bad_durations() -> None:
    world = World(SimSettings())
    with pytest.raises(ValueError, match="duration_s must be a finite number >= 0, got -1"):
        world.step(Thrust.zero(), -1.0)
    with pytest.raises(ValueError, match="got nan"):
        world.step(Thrust.zero(), float("nan"))
    world.step(Thrust.zero(), 0.0)
    assert world.t_s == 0.0
    world.step(Thrust.zero(), 0.025)
    assert world.t_s == pytest.approx(0.025)
