"""The avoidance layer's LiDAR track of the target, given back to guidance (``target_range_fix``).

While a detour has turned the camera off the target, guidance follows this fix; it must come only
from the track that the camera's fix was matched to, never from whatever lies where guidance's own
fixes point.
"""

from __future__ import annotations

import math

import pytest

from tests.unit.avoidance_world import Circle, Wall, World
from usvdash.config import AvoidanceSettings
from usvdash.pipeline.avoidance import Avoidance, TargetFix
from usvdash.pipeline.avoidance.decision import FixSource
from usvdash.types import Setpoint

S = AvoidanceSettings()
FOLLOW = Setpoint(0.0, 1.0)


def _fix(world: World, source: FixSource = "camera") -> TargetFix:
    target = world.circles[0]
    return TargetFix(math.hypot(target.x_m, target.y_m), math.atan2(target.y_m, target.x_m), source)


def _run(av: Avoidance, world: World, t0_s: float, seconds: float, source: FixSource) -> float:
    """10 Hz sweeps from the origin (heading east) with fixes of ``source``; returns the end time."""
    t = t0_s
    for _ in range(int(seconds * 10)):
        av.update(world.nav(0.0, 0.0, 0.0, 0.0, t), FOLLOW, _fix(world, source), t)
        world.step(0.1)
        t += 0.1
    return t


def test_the_target_track_gives_a_fix_and_keeps_giving_it_on_its_own_fixes() -> None:
    world = World(circles=[Circle(12.0, 0.0, 1.0, vy_m_s=0.5)])
    av = Avoidance(S)
    t = _run(av, world, 0.0, 2.0, "camera")
    fix = av.target_range_fix
    assert fix is not None and fix.t_s == pytest.approx(t - 0.1)
    # the range is to the middle of the returns seen (the near side of the hull)
    assert fix.range_m == pytest.approx(math.hypot(12.0, world.circles[0].y_m - 0.05) - 0.8, abs=0.3)
    # out of the camera's view: guidance now feeds the track's own fixes back; the same track goes on
    t = _run(av, world, t, 4.0, "range")
    fix = av.target_range_fix
    target = world.circles[0]
    assert fix is not None
    assert fix.bearing_world_rad == pytest.approx(math.atan2(target.y_m - 0.05, target.x_m), abs=0.05)


def test_a_new_track_where_guidance_points_gives_no_range_fix() -> None:
    world = World(circles=[Circle(12.0, 0.0, 1.0)])
    av = Avoidance(S)
    t = _run(av, world, 0.0, 2.0, "camera")
    assert av.target_range_fix is not None
    # the target's track dies (the boat went out of range), a buoy is found where the fixes point
    world.circles[0] = Circle(40.0, 0.0, 1.0)
    t = _run(av, world, t, 2.0, "range")
    world.circles[0] = Circle(12.0, 0.5, 0.5)
    _run(av, world, t, 2.0, "range")
    assert av.target_range_fix is None


def test_what_takes_over_the_hidden_targets_track_is_an_obstacle_not_the_target() -> None:
    """The camera sees the target over a low pier that hides it from the LiDAR; the pier's end,
    where the target was, feeds the target's track. With the camera's fix (20 m) matching nothing,
    that track's returns (11 m) are an obstacle; its fix says it no longer moves (guidance's gate
    then refuses it: 11 m is not the filter's 20 m)."""
    world = World(circles=[Circle(12.0, 0.0, 1.0)])
    av = Avoidance(S)
    t = _run(av, world, 0.0, 2.0, "camera")
    assert av.target_range_fix is not None
    world.circles[0] = Circle(11.5, 0.0, 0.6)  # the target is gone from the sweep; the pier end stays
    for _ in range(20):
        dec = av.update(world.nav(0.0, 0.0, 0.0, 0.0, t), FOLLOW, TargetFix(20.0, 0.0, "camera"), t)
        t += 0.1
    fix = av.target_range_fix
    assert fix is None or (not fix.moving and fix.range_m < 12.0)
    assert not any(tr.is_target for tr in dec.tracks)


def test_a_camera_box_on_another_boat_leaves_the_fix_on_the_target() -> None:
    """The tracker has walked onto another boat while the target's track lives: the fix stays
    with the target (so perception can see the box is off it), not with the boat the box is on."""
    world = World(circles=[Circle(12.0, 0.0, 1.0, vy_m_s=0.5), Circle(10.0, -5.0, 1.0)])
    av = Avoidance(S)
    t = _run(av, world, 0.0, 2.0, "camera")
    other = world.circles[1]
    for _ in range(10):
        fix = TargetFix(math.hypot(other.x_m, other.y_m), math.atan2(other.y_m, other.x_m), "camera")
        av.update(world.nav(0.0, 0.0, 0.0, 0.0, t), FOLLOW, fix, t)
        world.step(0.1)
        t += 0.1
    rf = av.target_range_fix
    target = world.circles[0]
    assert rf is not None and rf.moving
    assert rf.bearing_world_rad == pytest.approx(math.atan2(target.y_m, target.x_m), abs=0.05)


def test_a_new_pick_takes_the_new_boats_track() -> None:
    """The operator picks another boat: the fix follows it, not the first target's living track."""
    world = World(circles=[Circle(12.0, 0.0, 1.0, vy_m_s=0.5), Circle(10.0, -5.0, 1.0)])
    av = Avoidance(S)
    t = _run(av, world, 0.0, 2.0, "camera")
    other = world.circles[1]
    for _ in range(10):
        fix = TargetFix(math.hypot(other.x_m, other.y_m), math.atan2(other.y_m, other.x_m), "camera", pick=1)
        av.update(world.nav(0.0, 0.0, 0.0, 0.0, t), FOLLOW, fix, t)
        world.step(0.1)
        t += 0.1
    rf = av.target_range_fix
    assert rf is not None
    assert rf.bearing_world_rad == pytest.approx(math.atan2(other.y_m, other.x_m), abs=0.05)


def test_a_pier_the_camera_sees_the_target_over_is_never_the_target() -> None:
    """The target is behind a pier (hidden from the LiDAR, seen by the camera over it): the pier's
    returns lie where the fix points, but a body larger than any vessel is an obstacle, not the target."""
    world = World(walls=[Wall(6.0, -20.0, 6.0, 20.0)], circles=[Circle(12.0, 3.0, 0.5)])
    av = Avoidance(S)
    for k in range(20):
        t = 0.1 * k
        av.update(world.nav(0.0, 0.0, 0.0, 0.0, t), FOLLOW, _fix(world), t)
    tracks = av.update(world.nav(0.0, 0.0, 0.0, 0.0, 2.0), FOLLOW, _fix(world), 2.0).tracks
    assert tracks and not any(tr.is_target for tr in tracks)
    assert av.target_range_fix is None
    assert av.detour_fix is None  # no way round a wall wider than the grid: nothing planned
