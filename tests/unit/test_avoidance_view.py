"""The avoidance decision as the page draws it: body frame, thinned sweep, headings off the bow."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvdash.pipeline.avoidance import AvoidanceDecision, ObstacleTrack
from usvdash.pipeline.avoidance.view import AvoidanceViews, scan_view
from usvdash.types import LaserScan, NavState, Setpoint


def _scan(ranges: np.ndarray, t_s: float = 1.0) -> LaserScan:
    return LaserScan(t_s=t_s, angle_min_rad=-math.radians(135), angle_step_rad=math.radians(270) / 719,
                     ranges_m=ranges, range_min_m=0.04, range_max_m=30.0)


def test_a_thinned_sweep_keeps_the_nearest_return_of_each_group_at_its_angle() -> None:
    r = np.full(720, np.nan, np.float32)
    r[360:363] = (12.0, 11.5, 12.2)  # a buoy dead ahead
    r[0] = 40.0  # beyond range: no return
    view = scan_view(_scan(r), max_beams=240)
    assert len(view.ranges_cm) == 240 and view.angle_step_rad == pytest.approx(3 * math.radians(270) / 719)
    hits = [i for i, c in enumerate(view.ranges_cm) if c]
    assert hits == [120] and view.ranges_cm[120] == 1150  # beams 360..362 are group 120: the nearest
    centre = view.angle_min_rad + 120 * view.angle_step_rad
    assert centre == pytest.approx(_scan(r).angles_rad()[361], abs=1e-9)  # the group's middle beam
    assert view.ranges_cm[0] == 0


def test_tracks_and_headings_are_given_relative_to_the_bow() -> None:
    psi = math.pi / 2  # heading north
    nav = NavState(t_s=1.0, psi_rad=psi, x_m=10.0, y_m=5.0, scan=_scan(np.full(720, np.nan, np.float32)))
    vessel = ObstacleTrack(track_id=3, x_m=10.0, y_m=15.0, vx_m_s=1.0, vy_m_s=0.0, radius_m=1.2,
                           moving=True, is_target=False, rule="crossing-stand-on")
    decision = AvoidanceDecision(t_s=1.0, setpoint=Setpoint(psi - 0.5, 1.0), active=True, blocked=False,
                                 rule="crossing-stand-on", nearest_m=8.8, chosen_psi_rad=psi - 0.5,
                                 tracks=(vessel,), reason=None)
    view = AvoidanceViews(clearance_m=2.0).view(decision, nav, Setpoint(psi + 0.1, 1.5), (10.0, 5.0))
    (t,) = view.tracks
    assert (t.x_m, t.y_m) == pytest.approx((10.0, 0.0))  # 10 m north = 10 m ahead
    assert (t.vx_m_s, t.vy_m_s) == pytest.approx((0.0, -1.0))  # moving east = to starboard (y < 0)
    assert view.chosen_rel_rad == pytest.approx(-0.5) and view.desired_rel_rad == pytest.approx(0.1)
    assert view.active and view.rule == "crossing-stand-on" and view.clearance_m == 2.0
    assert view.scan is not None and not any(view.scan.ranges_cm)
    no_fix = AvoidanceViews(clearance_m=2.0).view(decision, nav, None, None)
    assert no_fix.tracks == [] and no_fix.desired_rel_rad is None  # no frame to place tracks in


def test_the_way_round_is_given_in_the_body_frame_and_thinned() -> None:
    psi = math.pi / 2  # heading north: world east is to starboard
    nav = NavState(t_s=1.0, psi_rad=psi, x_m=0.0, y_m=0.0, scan=_scan(np.full(720, np.nan, np.float32)))
    way = tuple((0.5 * k, 0.0) for k in range(100))  # 50 m east
    decision = AvoidanceDecision(1.0, Setpoint(0.0, 1.0), True, False, None, 5.0, 0.0, (), "going round", way)
    view = AvoidanceViews(clearance_m=2.0).view(decision, nav, Setpoint(psi, 1.0), (0.0, 0.0))
    assert 2 <= len(view.detour_m) <= 40
    assert view.detour_m[0] == pytest.approx((0.0, 0.0))
    assert view.detour_m[-1][0] == pytest.approx(0.0, abs=1e-6) and view.detour_m[-1][1] < -45.0  # to starboard
    straight = AvoidanceDecision(1.0, Setpoint(0.0, 1.0), False, False, None, 5.0, 0.0, (), None)
    assert AvoidanceViews(clearance_m=2.0).view(straight, nav, None, None).detour_m == []


def test_the_sweep_is_thinned_once_per_sweep() -> None:
    views = AvoidanceViews(clearance_m=2.0)
    decision = AvoidanceDecision(1.0, None, False, False, None, None, None, (), None)
    r = np.full(720, 9.0, np.float32)
    first = views.view(decision, NavState(t_s=1.0, psi_rad=0.0, scan=_scan(r, 1.0)), None, None).scan
    again = views.view(decision, NavState(t_s=1.02, psi_rad=0.0, scan=_scan(r, 1.0)), None, None).scan
    newer = views.view(decision, NavState(t_s=1.04, psi_rad=0.0, scan=_scan(r * 2, 1.04)), None, None).scan
    assert again is first and newer is not first
    assert newer is not None and set(newer.ranges_cm) == {1800}
