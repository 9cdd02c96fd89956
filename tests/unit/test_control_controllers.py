"""The three control laws on the nonlinear reference plant, plus registry and bad-input checks."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.config import VehicleSettings
from usvdash.control import Mixer, available_controllers, make_controller
from usvdash.control.base import BaseController, Plant
from usvdash.control.pid import PidController
from usvdash.control.smc import SmcController, surface_integral_rate
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.types import Setpoint, VehicleState, Wrench

NAMES = ["pid", "smc", "lqr"]


def closed_loop(
    name: str, setpoint: Setpoint | Callable[[float], Setpoint], *, duration_s: float = 15.0,
    moment_n_m: float | Callable[[float], float] = 0.0, force_n: float = 0.0, psi0: float = 0.0,
    gains: dict[str, Any] | None = None,
) -> list[VehicleState]:
    """Control at 50 Hz on the nonlinear plant (semi-implicit Euler at 5 ms), through the mixer.

    ``moment_n_m``: a constant yaw moment, or one of time (s), evaluated at every plant step."""
    p = Plant.from_settings(VehicleSettings())
    ctrl, mixer = make_controller(name, **dict(gains or {})), Mixer()
    u = r = 0.0
    psi = psi0
    out = []
    dt_c, dt = 0.02, 0.005
    for k in range(int(duration_s / dt_c)):
        state = VehicleState(psi_rad=psi, u_m_s=u, r_rad_s=r, t_s=k * dt_c)
        sp = setpoint(k * dt_c) if callable(setpoint) else setpoint
        thrust = mixer.mix(ctrl.step(state, sp, dt_c))
        assert ctrl.fault is None
        t1, t2 = thrust.left_n + thrust.right_n, thrust.right_n - thrust.left_n
        for i in range(int(dt_c / dt)):
            m_n_m = moment_n_m(k * dt_c + i * dt) if callable(moment_n_m) else moment_n_m
            u += dt * (t1 + force_n - p.surge_drag_n(u)) / p.m_kg
            r += dt * (p.arm_m * t2 + m_n_m - p.yaw_drag_n_m(r)) / p.i_kg_m2
            psi += dt * r
        out.append(state)
    return out


def wrapped(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


@pytest.mark.parametrize("name", NAMES)
def test_step_response_settles(name: str) -> None:
    run = closed_loop(name, Setpoint(1.0, 1.0))
    tail = run[-100:]  # last 2 s
    assert max(abs(wrapped(s.psi_rad - 1.0)) for s in tail) < 0.03
    assert max(abs(s.u_m_s - 1.0) for s in tail) < 0.05
    overshoot = max(s.psi_rad for s in run) - 1.0
    assert overshoot < 0.25, f"{name} heading overshoot {overshoot:.3f} rad"


@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_integral_action_removes_disturbance_bias(name: str) -> None:
    run = closed_loop(name, Setpoint(0.5, 1.0), duration_s=40.0, moment_n_m=3.0, force_n=-8.0)
    tail = run[-100:]
    assert abs(np.mean([wrapped(s.psi_rad - 0.5) for s in tail])) < 0.01
    assert abs(np.mean([s.u_m_s - 1.0 for s in tail])) < 0.02


def test_smc_bias_stays_inside_boundary_layer_bound_without_integral() -> None:
    """Without its surface integral SMC keeps a small bias: |s| <= phi |delta| / (I k)."""
    run = closed_loop("smc", Setpoint(0.5, 1.0), duration_s=30.0, moment_n_m=3.0,
                      gains={"ki_psi_1_s2": 0.0})
    ctrl = make_controller("smc")
    assert isinstance(ctrl, SmcController)
    g, p = ctrl.gains, ctrl.plant
    bound_rad = g.phi_psi_rad_s * 3.0 / (p.i_kg_m2 * g.k_psi_rad_s2) / g.lambda_1_s
    bias = abs(np.mean([wrapped(s.psi_rad - 0.5) for s in run[-100:]]))
    assert 0.0 < bias <= bound_rad * 1.05


def test_smc_surface_integral_removes_the_bias() -> None:
    run = closed_loop("smc", Setpoint(0.5, 1.0), duration_s=40.0, moment_n_m=3.0, force_n=-8.0)
    tail = run[-100:]
    assert abs(np.mean([wrapped(s.psi_rad - 0.5) for s in tail])) < 0.005
    assert abs(np.mean([s.u_m_s - 1.0 for s in tail])) < 0.02


def test_smc_surface_integral_keeps_charging_when_only_the_rate_leaves_the_layer() -> None:
    """Waves beyond the reaching bound (20 N m at 3 rad/s, above ``I k_psi`` = 14 N m, on a 3 N m
    mean) kick ``s`` out of the layer every cycle while the heading error stays small. Charging at
    the edge's rate there keeps the mean error small; the integral gated to the layer alone
    (issue 34's first form) dropped the outer part of every kick and left 0.25 rad."""
    run = closed_loop("smc", Setpoint(0.5, 1.0), duration_s=60.0,
                      moment_n_m=lambda t_s: 3.0 + 20.0 * math.sin(3.0 * t_s))
    tail = [wrapped(s.psi_rad - 0.5) for s in run[-1000:]]  # last 20 s
    assert abs(float(np.mean(tail))) < 0.08, f"mean heading error {np.mean(tail):.3f} rad"
    assert max(abs(e) for e in tail) < 0.3


@given(s_rad_s=st.floats(-3.0, 3.0), e_rad=st.floats(-3.2, 3.2), phi_rad_s=st.floats(0.05, 1.0),
       lambda_1_s=st.floats(0.2, 3.0), ds_rad_s=st.floats(-0.5, 0.5))
def test_smc_surface_integral_rate(s_rad_s: float, e_rad: float, phi_rad_s: float,
                                   lambda_1_s: float, ds_rad_s: float) -> None:
    """``s`` inside the layer; outside it ``phi`` towards ``s`` near the setpoint (continuous across
    the edge: no jump from ``phi`` to 0 as ``|s|`` crosses ``phi``), 0 while reaching a large error."""
    rate = surface_integral_rate(s_rad_s, e_rad, lambda_1_s, phi_rad_s)
    assert abs(rate) <= phi_rad_s and rate * s_rad_s >= 0.0
    if abs(s_rad_s) < phi_rad_s:
        assert rate == s_rad_s
    elif abs(lambda_1_s * e_rad) >= phi_rad_s:
        assert rate == 0.0
    else:
        other = surface_integral_rate(s_rad_s + ds_rad_s, e_rad, lambda_1_s, phi_rad_s)
        assert abs(other - rate) <= abs(ds_rad_s) + 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_heading_ramp_is_tracked_without_lag(name: str) -> None:
    """A pursuit on a curve: psi_d = w t. SMC needs its r_d estimate; PID/LQR their integrators."""
    w = 0.1
    run = closed_loop(name, lambda t: Setpoint(w * t, 1.0), duration_s=40.0)
    lag = [wrapped(s.psi_rad - w * s.t_s) for s in run[-250:]]
    assert abs(float(np.mean(lag))) < 0.02, f"{name} lags a {w} rad/s turn by {np.mean(lag):.3f} rad"


@pytest.mark.parametrize("name", NAMES)
def test_heading_error_is_wrapped(name: str) -> None:
    """psi_d just across +-pi from psi: the short way is a small right turn (T2 < 0)."""
    w = make_controller(name).step(
        VehicleState(psi_rad=-math.pi + 0.1), Setpoint(math.pi - 0.1, 0.0), 0.02
    )
    assert w.t2_n < 0
    assert abs(w.t2_n) < 60.0


@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_anti_windup_after_long_saturation(name: str) -> None:
    ctrl = make_controller(name)
    stuck = VehicleState(psi_rad=0.0, u_m_s=0.0)
    for _ in range(1000):  # 20 s held at 3 rad heading error, full speed demand
        ctrl.step(stuck, Setpoint(3.0, 2.0), 0.02)
    released = ctrl.step(VehicleState(psi_rad=3.0, u_m_s=2.0), Setpoint(3.0, 2.0), 0.02)
    assert abs(released.t2_n) < 5.0, f"{name} integrator wound up: T2 = {released.t2_n:.1f} N"


def test_pid_derivative_on_measurement_no_setpoint_kick() -> None:
    ctrl = make_controller("pid", ki_psi_n_rad_s=0.0, rd_ff=0.0)  # without the setpoint-rate feed-forward
    assert isinstance(ctrl, PidController)
    state = VehicleState(psi_rad=0.0, r_rad_s=0.0)
    before = ctrl.step(state, Setpoint(0.0, 0.0), 0.02)
    after = ctrl.step(state, Setpoint(0.2, 0.0), 0.02)
    assert after.t2_n - before.t2_n == pytest.approx(ctrl.gains.kp_psi_n_rad * 0.2)


@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_bumpless_transfer_matches_previous_wrench(name: str) -> None:
    ctrl = make_controller(name)
    assert isinstance(ctrl, BaseController)
    state, sp, last = VehicleState(psi_rad=0.1, u_m_s=0.8, r_rad_s=0.05), Setpoint(0.2, 1.0), Wrench(30.0, 5.0)
    ctrl.reset()
    ctrl.bumpless(state, sp, last)
    w = ctrl.step(state, sp, 0.02)
    assert w.t1_n == pytest.approx(last.t1_n, abs=1.0) and w.t2_n == pytest.approx(last.t2_n, abs=1.0)
    ctrl.reset()
    cold = ctrl.step(state, sp, 0.02)
    assert abs(cold.t1_n - last.t1_n) + abs(cold.t2_n - last.t2_n) > 2.0  # preload did matter


BAD = st.sampled_from([float("nan"), float("inf"), -float("inf")])


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(NAMES), st.sampled_from(["psi_rad", "u_m_s", "r_rad_s", "sp_psi", "sp_u", "dt"]), BAD)
def test_non_finite_input_gives_zero_thrust_and_fault(name: str, field: str, bad: float) -> None:
    ctrl = make_controller(name)
    state = VehicleState(psi_rad=0.3, u_m_s=0.5, r_rad_s=0.1)
    sp, dt = Setpoint(0.0, 1.0), 0.02
    if field in ("psi_rad", "u_m_s", "r_rad_s"):
        state = VehicleState(**{**state.__dict__, field: bad})
    elif field == "sp_psi":
        sp = Setpoint(bad, 1.0)
    elif field == "sp_u":
        sp = Setpoint(0.0, bad)
    else:
        dt = bad
    w = ctrl.step(state, sp, dt)
    assert (w.t1_n, w.t2_n) == (0.0, 0.0)
    assert ctrl.fault is not None and ("nan" in ctrl.fault or "inf" in ctrl.fault)
    thrust = Mixer().mix(w)
    assert (thrust.left_n, thrust.right_n) == (0.0, 0.0)
    good = ctrl.step(VehicleState(psi_rad=0.3, u_m_s=0.5), Setpoint(0.0, 1.0), 0.02)
    assert ctrl.fault is None and math.isfinite(good.t1_n) and math.isfinite(good.t2_n)


def test_registry_lists_all_three_with_descriptions() -> None:
    names = available_controllers()
    assert sorted(names) == ["lqr", "pid", "smc"]
    assert all(len(d) > 20 for d in names.values())
    for name in names:
        ctrl = make_controller(name)
        assert type(ctrl).__doc__ and ctrl.fault is None


def test_unknown_controller_lists_choices() -> None:
    with pytest.raises(UnknownNameError, match="controller 'mpc' unknown; choose one of: lqr, pid, smc"):
        make_controller("mpc")


@pytest.mark.parametrize(("name", "valid"), [("pid", "kp_psi_n_rad"), ("smc", "lambda_1_s"), ("lqr", "psi_max_rad")])
def test_unknown_gain_lists_valid_gains(name: str, valid: str) -> None:
    with pytest.raises(ConfigError, match=f"controller '{name}' has no parameter 'kp'; choose from: .*{valid}"):
        make_controller(name, kp=1.0)


@pytest.mark.parametrize(("name", "gain", "value", "why"), [
    ("pid", "kp_psi_n_rad", float("nan"), "must be finite"),
    ("smc", "phi_psi_rad_s", 0.0, "must be > 0"),
    ("pid", "ki_u_n_m", -1.0, "must be >= 0"),
    ("lqr", "t1_max_n", "big", "must be a number"),
])
def test_bad_gain_values_are_refused(name: str, gain: str, value: object, why: str) -> None:
    with pytest.raises(ConfigError, match=f"{name} gain '{gain}' {why}"):
        params: dict[str, Any] = {gain: value}
        make_controller(name, **params)


def test_gain_override_changes_the_law() -> None:
    state, sp = VehicleState(), Setpoint(0.2, 0.0)
    soft = make_controller("pid", kp_psi_n_rad=10.0).step(state, sp, 0.02)
    stiff = make_controller("pid", kp_psi_n_rad=50.0).step(state, sp, 0.02)
    assert stiff.t2_n > soft.t2_n > 0
