"""Obstacle and encounter scenes: geometry at the start, and a follower that does not avoid
comes within the clearance of something (the boats run alone, the USV on its nominal path)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvdash.config import ENCOUNTER_RULES, ENCOUNTER_SCENARIOS, OBSTACLE_SCENARIOS, SimSettings, VehicleSettings
from usvdash.sim import World, expected_rule
from usvdash.sim.obstacles import hull_corners
from usvdash.sim.scan import rectangle_corners
from usvdash.sim.scenes import NOMINAL_CLEARANCE_M, NOMINAL_STANDOFF_M, OVERTAKEN_T_S, scene
from usvdash.types import Thrust, wrap_angle

DT_S = 0.1


def _world(name: str) -> World:
    return World(SimSettings.model_validate({"target": {"scenario": name}}))


def _nominal_run(name: str, duration_s: float = 80.0) -> tuple[float, float, float]:
    """(least USV clearance to obstacles and vessels, least target clearance to them, least USV
    clearance to the target) with the USV on the target's track ``NOMINAL_STANDOFF_M`` behind."""
    w = _world(name)
    usv = VehicleSettings()
    delay = int(round(NOMINAL_STANDOFF_M / w.settings.target.speed_m_s / DT_S))
    start = w.settings.target.start_distance_m - NOMINAL_STANDOFF_M
    track: list[tuple[float, float, float]] = []
    least_usv = least_target = least_usv_target = math.inf
    for k in range(int(duration_s / DT_S)):
        t = w.target_boat
        track.append((t.x_m, t.y_m, t.psi_rad))
        x, y, psi = track[k - delay] if k >= delay else (start + k * DT_S * t.u_m_s, 0.0, 0.0)
        c = w.clearances(rectangle_corners(x, y, psi, usv.length_m, usv.beam_m))
        least_usv = min([least_usv, *c["obstacles_m"], *c["vessels_m"]])
        least_usv_target = min(least_usv_target, c["target_m"])
        tc = w.clearances(hull_corners(t))
        least_target = min([least_target, *tc["obstacles_m"], *tc["vessels_m"]])
        w.step(Thrust.zero(), DT_S)
    return least_usv, least_target, least_usv_target


@pytest.mark.parametrize("name", [*OBSTACLE_SCENARIOS, *ENCOUNTER_SCENARIOS])
def test_following_without_avoiding_breaks_the_clearance_but_the_target_gets_through(name: str) -> None:
    usv, target, usv_target = _nominal_run(name)
    assert usv < NOMINAL_CLEARANCE_M, f"{name}: nominal follower keeps {usv:.2f} m"
    assert target > 0.2, f"{name}: the target itself touches something ({target:.2f} m)"
    assert usv_target > 4.0


def test_the_target_passes_the_overtaken_slow_vessel_wide() -> None:
    """Farther than the avoidance layer's 2 m join distance (hull to hull): else the slow vessel
    is taken for a piece of the target while the USV overtakes it."""
    _, target, _ = _nominal_run("overtaking")
    assert target > 2.5


def test_gap_is_too_narrow_for_the_usv_and_wide_enough_for_the_target() -> None:
    a, b = (o.settings for o in _world("gap").obstacles)
    gap_m = abs(a.y_m - b.y_m) - (a.beam_m + b.beam_m) / 2  # type: ignore[union-attr]
    assert SimSettings().target.beam_m < gap_m < VehicleSettings().beam_m + 2 * NOMINAL_CLEARANCE_M


def _relative(name: str) -> tuple[float, float, float]:
    """The vessel's bearing from the nominal follower at t = 0 (> 0 left), its course relative
    to the USV's, and its speed over the target's."""
    w = _world(name)
    (v,) = w.vessels
    x0 = w.settings.target.start_distance_m - NOMINAL_STANDOFF_M
    return (math.degrees(math.atan2(v.y_m, v.x_m - x0)), math.degrees(wrap_angle(v.psi_rad)),
            v.u_m_s / w.settings.target.speed_m_s)


def test_encounter_geometry_matches_its_name() -> None:
    b, c, _ = _relative("crossing-starboard")
    assert -112.5 < b < -10 and 45 < c < 135  # from starboard, heading across our bow to port
    b, c, _ = _relative("crossing-port")
    assert 10 < b < 112.5 and -135 < c < -45
    b, c, _ = _relative("head-on")
    assert abs(b) < 6 and abs(c) > 174  # Rule 14: ahead, reciprocal course
    b, c, ratio = _relative("overtaking")
    assert 0 < b < 45 and -20 < c < -5 and ratio < 1  # slower, ahead on the port bow, converging
    b, c, ratio = _relative("overtaken")
    # faster, from the starboard quarter (more than 22.5 deg abaft the beam, inside the 270 deg
    # scanner's view), on a course converging with ours
    assert -135 < b < -112.5 and 10 < c < 80 and ratio > 1


def _vessel_seen(w: World, x_m: float, y_m: float, psi_rad: float) -> bool:
    """The scan from this pose has returns on the (single) vessel's hull."""
    (v,) = w.vessels
    w._state = (x_m, y_m, psi_rad, 0.0, 0.0, 0.0)
    pts = w.scan().points_body()
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    wx, wy = x_m + c * pts[:, 0] - s * pts[:, 1], y_m + s * pts[:, 0] + c * pts[:, 1]
    return int(np.sum(np.hypot(wx - v.x_m, wy - v.y_m) <= v.look.length_m / 2 + 0.2)) >= 3


def test_the_overtaker_is_in_view_abaft_the_beam_all_the_way_in() -> None:
    """On its collision course with the nominal follower the overtaker's bearing holds: once
    within the LiDAR's range it is seen on every scan, from the rule-13 sector, until alongside."""
    w = _world("overtaken")
    (v,) = w.vessels
    t = w.settings.target
    seen = 0
    for k in range(int(OVERTAKEN_T_S / 0.5)):  # until it meets the follower
        x = t.start_distance_m - NOMINAL_STANDOFF_M + t.speed_m_s * 0.5 * k
        rng = math.hypot(v.x_m - x, v.y_m)
        if 4.0 < rng < w.settings.lidar.range_max_m - 2.0:
            bearing = math.degrees(math.atan2(v.y_m, v.x_m - x))
            assert -135 < bearing < -112.5, f"t = {0.5 * k:.1f} s: bearing {bearing:.1f} deg"
            assert _vessel_seen(w, x, 0.0, 0.0), f"t = {0.5 * k:.1f} s: unseen {rng:.1f} m off"
            seen += 1
        w.step(Thrust.zero(), 0.5)
    assert seen >= 30  # 15 s and more in view before it draws level


@pytest.mark.parametrize(("astern_m", "seen"), [(25.0, False), (10.0, False), (5.0, False), (4.0, True)])
def test_a_vessel_straight_up_the_wake_is_unseen_until_close(astern_m: float, seen: bool) -> None:
    """A documented limit, not a scene: the 270 deg scanner is blind +-45 deg astern, so a vessel
    up our wake 1.6 m off our line (the `overtaken` scene before) shows only once its bow is about
    2 m behind us: too late for a stand-on vessel to open the clearance."""
    w = World(SimSettings.model_validate({
        "target": {"scenario": "line"},
        "vessels": [{"x_m": -astern_m, "y_m": -1.6, "psi_rad": 0.0, "speed_m_s": 0.0, "beam_m": 1.2}]}))
    assert w.settings.lidar.fov_deg == 270.0
    assert _vessel_seen(w, 0.0, 0.0, 0.0) is seen


def test_every_encounter_has_its_rule_and_obstacle_scenes_have_none() -> None:
    for name in ENCOUNTER_SCENARIOS:
        assert expected_rule(name) == ENCOUNTER_RULES[name] == scene(SimSettings().target.model_copy(
            update={"scenario": name})).rule
        assert _world(name).vessel_rules == [ENCOUNTER_RULES[name]]
    for name in (*OBSTACLE_SCENARIOS, "line", "evasive"):
        assert expected_rule(name) is None
        assert _world(name).vessels == []


def test_scan_sees_the_gap_boats_when_near() -> None:
    w = _world("gap")
    w._state = (25.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # 8 m before the gap
    scan = w.scan()
    pts = scan.points_body()
    assert np.any((pts[:, 1] > 1.4) & (pts[:, 0] > 4)) and np.any((pts[:, 1] < -1.4) & (pts[:, 0] > 4))
