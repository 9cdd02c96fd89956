"""Segmentation, target association and the obstacle tracker on hand-made scans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.unit.avoidance_world import Circle, Wall, World
from usvdash.pipeline.avoidance import TargetFix
from usvdash.pipeline.avoidance.association import target_cluster
from usvdash.pipeline.avoidance.segment import segment
from usvdash.pipeline.avoidance.tracks import ObstacleTracker, TrackerParams, to_world


def test_segment_splits_objects_and_measures_them() -> None:
    world = World(circles=[Circle(10.0, 0.0, 1.0), Circle(0.0, 6.0, 0.5)], walls=[Wall(-5.0, -8.0, 5.0, -8.0)])
    cl = segment(world.scan(0.0, 0.0, 0.0))
    assert cl.n == 3
    near = np.sort(cl.nearest_m)
    assert near == pytest.approx([5.5, 8.0, 9.0], abs=0.05)
    ahead = int(np.argmin(np.abs(cl.bearing_rad)))
    assert cl.centroid[ahead, 0] == pytest.approx(9.3, abs=0.3)  # the visible arc's centroid
    wall = int(np.argmax(cl.radius_m))
    assert cl.radius_m[wall] > 4.0 and cl.bearing_rad[wall] < 0


def test_segment_of_an_empty_scan_and_a_full_ring() -> None:
    assert segment(World().scan(0.0, 0.0, 0.0)).n == 0
    ring = World(circles=[Circle(0.0, 0.0, 5.0)])
    # from inside a ring every beam hits it: one cluster, even across the scan's seam
    sc = ring.scan(0.0, 0.0, 0.0)
    inside = World(walls=[Wall(5 * math.cos(a), 5 * math.sin(a), 5 * math.cos(b), 5 * math.sin(b))
                          for a, b in zip(np.linspace(0, 2 * math.pi, 73)[:-1], np.linspace(0, 2 * math.pi, 73)[1:],
                                          strict=True)])
    assert sc.valid().sum() == 0 or segment(sc).n >= 1
    assert segment(inside.scan(0.0, 0.0, 0.0)).n == 1


def test_the_target_cluster_is_the_one_at_the_fix() -> None:
    world = World(circles=[Circle(8.0, 0.0, 0.6), Circle(8.0, 2.5, 0.6), Circle(3.0, -1.5, 0.3)])
    cl = segment(world.scan(0.0, 0.0, 0.0))
    j = target_cluster(cl, TargetFix(7.4, 0.0), 0.2, 2.5)
    assert j is not None and cl.centroid[j, 0] == pytest.approx(7.6, abs=0.3) and abs(cl.centroid[j, 1]) < 0.2
    # bearing only (no range): the cluster at that bearing
    assert target_cluster(cl, TargetFix(None, 0.02), 0.2, 2.5) == j
    assert target_cluster(cl, TargetFix(None, -0.46), 0.2, 2.5) not in (None, j)  # the buoy
    assert target_cluster(cl, TargetFix(7.4, 1.2), 0.2, 2.5) is None
    assert target_cluster(cl, None, 0.2, 2.5) is None


def test_to_world_rotates_and_translates() -> None:
    out = to_world(np.array([[1.0, 0.0], [0.0, 1.0]]), 10.0, 5.0, math.pi / 2)
    assert out == pytest.approx(np.array([[10.0, 6.0], [9.0, 5.0]]))


def test_tracks_are_born_after_m_of_n_hits_die_after_misses_and_keep_their_ids() -> None:
    tr = ObstacleTracker(TrackerParams(birth_hits=3, birth_window=5, max_misses=4))
    a0, b0 = np.array([10.0, 0.0]), np.array([0.0, 10.0])
    va, vb = np.array([-1.0, 0.0]), np.array([0.0, 0.0])
    for k in range(2):
        t = 0.1 * k
        tr.step(t, np.array([a0 + va * t, b0 + vb * t]), np.array([0.5, 0.5]))
    assert tr.confirmed() == []  # two hits: not yet
    for k in range(2, 30):
        t = 0.1 * k
        tr.step(t, np.array([b0 + vb * t, a0 + va * t]), np.array([0.5, 0.5]))  # order swapped
    conf = tr.confirmed()
    assert len(conf) == 2 and sorted(t.track_id for t in conf) == [1, 2]
    moving = [t for t in conf if tr.is_moving(t)]
    assert len(moving) == 1 and moving[0].v[0] == pytest.approx(-1.0, abs=0.15)
    # a single flicker never becomes a track
    tr.step(3.0, np.array([b0, a0 + va * 3.0, [20.0, 20.0]]), np.array([0.5, 0.5, 0.2]))
    for k in range(31, 36):
        t = 0.1 * k
        tr.step(t, np.array([b0]), np.array([0.5]))  # the moving one is gone
    ids = sorted(t.track_id for t in tr.tracks)
    assert ids == [1] or ids == [2]
    assert all(t.confirmed for t in tr.tracks)


def test_a_few_spray_returns_side_by_side_are_clutter_with_the_default_settings() -> None:
    """Found in a 120 s storm trial: three spray returns within four beams, 0.3-0.4 m off the
    sensor, passed a 3-point test and made avoidance kick the boat for two periods. An object 0.3 m
    across that close gives over a hundred beams; four adjacent returns are spray."""
    from usvdash.config import AvoidanceSettings

    need = AvoidanceSettings().clutter_min_points
    world = World(circles=[Circle(9.0, 0.0, 0.15)])  # 0.3 m across at 9 m: 5 beams
    sc = world.scan(0.0, 0.0, 0.0)
    r = sc.ranges_m.copy()
    r[[100, 102, 103, 104]] = (0.36, 0.34, 0.35, 0.33)  # spray, side by side
    cl = segment(type(sc)(0.0, sc.angle_min_rad, sc.angle_step_rad, r, 0.05, 30.0), min_points=need)
    assert cl.n == 1 and cl.nearest_m[0] == pytest.approx(8.85, abs=0.05)  # only the small post is real


def test_spray_returns_next_to_the_hull_are_clutter_not_obstacles() -> None:
    world = World(circles=[Circle(10.0, 0.0, 1.0)])
    sc = world.scan(0.0, 0.0, 0.0)
    r = sc.ranges_m.copy()
    rng = np.random.default_rng(0)
    r[rng.integers(0, 720, 6)] = rng.uniform(0.3, 1.5, 6)  # single-beam spray
    r[400:430] = 1.2  # ...but a real object 1.2 m off is kept
    cl = segment(type(sc)(0.0, sc.angle_min_rad, sc.angle_step_rad, r, 0.05, 30.0))
    assert cl.n == 2
    assert np.sort(cl.nearest_m) == pytest.approx([1.2, 9.0], abs=0.05)
