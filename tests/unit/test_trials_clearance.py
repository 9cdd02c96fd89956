"""Clearance, collision and COLREG-violation metrics on hand-made series with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvdash.trials.metrics import compute_metrics, contact_episodes, rule_violated
from usvdash.trials.report import CHECKS

from .test_trials_metrics import synthetic

N = 200


Track = tuple[np.ndarray, np.ndarray, np.ndarray]


def _line(x0: float, y0: float, psi: float, speed: float, dt: float = 0.1) -> Track:
    t = np.arange(N) * dt
    return x0 + speed * math.cos(psi) * t, y0 + speed * math.sin(psi) * t, np.full(N, psi)


def _clear(usv: Track, vessel: Track, size_m: float = 1.5) -> np.ndarray:
    """A rough hull-to-hull gap: centre distance minus a fixed allowance."""
    return np.hypot(usv[0] - vessel[0], usv[1] - vessel[1]) - size_m


def test_contact_episodes_count_runs() -> None:
    assert contact_episodes(np.array([1.0, 0.0, -0.1, 0.5, 0.0, 1.0, 0.0])) == 3
    assert contact_episodes(np.array([0.0, 0.0, 1.0])) == 1
    assert contact_episodes(np.array([0.1, 2.0])) == 0


def test_clearance_metrics_from_series() -> None:
    s = synthetic(n=N)
    s.update({
        "ctl_clear_target": np.full(N, 6.0),
        "ctl_clear_obstacles": np.column_stack([np.linspace(5.0, 1.0, N), np.where(np.arange(N) % 50 < 3, 0.0, 3.0)]),
        "ctl_clear_vessels": np.full((N, 1), 2.5),
        "ctl_vessel_x": np.full((N, 1), 50.0), "ctl_vessel_y": np.zeros((N, 1)), "ctl_vessel_psi": np.zeros((N, 1)),
        "meta_vessel_rules": np.asarray(["overtaken"]), "meta_clearance_m": np.asarray(2.0),
    })
    m = compute_metrics(s)
    assert m["min_clearance_m"] == 0.0 and m["min_clearance_obstacles_m"] == 0.0
    assert m["collisions"] == 4.0  # obstacle 2 touches in 4 separate runs of steps
    assert m["rule_violations"] == 0.0
    s["ctl_clear_obstacles"] = np.full((N, 2), 3.0)
    m = compute_metrics(s)
    assert (m["min_clearance_m"], m["min_clearance_obstacles_m"], m["collisions"]) == (2.5, 2.5, 0.0)
    checks = {label: ok(m, 8.0) for label, ok in CHECKS}
    assert all(v for k, v in checks.items() if "clearance" in k or "collision" in k or "COLREG" in k)


def test_old_run_files_give_nan() -> None:
    m = compute_metrics(synthetic(n=N))
    assert all(math.isnan(m[k]) for k in ("min_clearance_m", "collisions", "rule_violations"))


def test_head_on_must_pass_port_to_port() -> None:
    usv = _line(0.0, 0.0, 0.0, 1.0)
    port = _line(30.0, 3.0, math.pi, 1.0)
    starboard = _line(30.0, -3.0, math.pi, 1.0)
    assert not rule_violated("head-on", usv, port, _clear(usv, port), 2.0)
    assert rule_violated("head-on", usv, starboard, _clear(usv, starboard), 2.0)
    never_abeam = _line(60.0, 0.0, math.pi, 0.01)
    assert not rule_violated("head-on", usv, never_abeam, np.full(N, 5.0), 2.0)


def test_give_way_must_not_cross_ahead_of_the_bow() -> None:
    usv = _line(0.0, 0.0, 0.0, 1.0)  # east along y = 0, crossing x = 10 at t = 10 s
    late = _line(10.0, -20.0, math.pi / 2, 1.0)  # vessel 10 m short of our line then: we cross ahead
    early = _line(10.0, -2.0, math.pi / 2, 1.0)  # vessel past our line when we get there: astern
    assert rule_violated("crossing-give-way", usv, late, np.full(N, 5.0), 2.0)
    assert not rule_violated("crossing-give-way", usv, early, np.full(N, 5.0), 2.0)


def test_overtaking_keeps_clear_and_stand_on_only_on_contact() -> None:
    usv = _line(0.0, 0.0, 0.0, 1.0)
    vessel = _line(10.0, 2.5, 0.0, 0.5)
    close = np.full(N, 1.2)
    assert rule_violated("overtaking", usv, vessel, close, 2.0)
    assert not rule_violated("overtaking", usv, vessel, close + 1.0, 2.0)
    for rule in ("crossing-stand-on", "overtaken"):
        assert not rule_violated(rule, usv, vessel, close, 2.0)
        assert rule_violated(rule, usv, vessel, np.where(np.arange(N) == 50, 0.0, close), 2.0)


@pytest.mark.parametrize("rule", ["head-on", "crossing-give-way", "overtaking"])
def test_contact_is_a_violation_whatever_the_rule(rule: str) -> None:
    usv = _line(0.0, 0.0, 0.0, 1.0)
    vessel = _line(10.0, 3.0, math.pi, 1.0)
    assert rule_violated(rule, usv, vessel, np.where(np.arange(N) == 10, -0.1, 9.0), 2.0)
