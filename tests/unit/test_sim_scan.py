"""The planar LiDAR sweep: geometry of returns, occlusion, field of view, noise, dropouts, spray."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvdash.config import LidarSettings, SimSettings
from usvdash.presets import apply_preset
from usvdash.sim import World
from usvdash.sim.scan import Scanner, Shapes, polygon_segments, rectangle_corners
from usvdash.types import Thrust


def _sim(**fields: object) -> SimSettings:
    return SimSettings.model_validate(fields)


QUIET = LidarSettings(scan_dropout_prob=0.0, spray_clutter_per_sweep=0.0)


def _sweep(shapes: Shapes, s: LidarSettings = QUIET, seed: int = 0, spray: float = 0.0) -> np.ndarray:
    scan = Scanner(s, np.random.default_rng(seed)).sweep(0.0, 0.0, 0.0, 0.0, shapes, spray)
    return scan.ranges_m


def _wall(x_m: float, half_m: float = 20.0) -> np.ndarray:
    return np.array([[x_m, -half_m, x_m, half_m]])


def test_beam_layout_spans_the_field_of_view() -> None:
    scan = Scanner(LidarSettings(), np.random.default_rng(0)).sweep(0, 0, 0, 0, Shapes.build([], []))
    a = scan.angles_rad()
    assert scan.n_beams == 720
    assert math.degrees(a[0]) == pytest.approx(-135.0) and math.degrees(a[-1]) == pytest.approx(135.0)
    assert np.all(np.isnan(scan.ranges_m))  # open water: no returns


def test_buoy_appears_on_the_right_beams_at_the_right_range() -> None:
    d, brg, r = 10.0, math.radians(30.0), 0.4
    ranges = _sweep(Shapes.build([(d * math.cos(brg), d * math.sin(brg), r)], []))
    scan_angles = Scanner(QUIET, np.random.default_rng(0)).angles_body
    hit = np.isfinite(ranges)
    half = math.asin(r / d)
    assert hit.any()
    assert np.all(np.abs(scan_angles[hit] - brg) <= half + 1e-9)  # only beams that graze the buoy
    centre = int(np.argmin(np.abs(scan_angles - brg)))
    assert hit[centre] and ranges[centre] == pytest.approx(d - r, abs=0.05)  # 5 sigma + 1 mm of chord


def test_wall_ahead_gives_x_over_cos() -> None:
    ranges = _sweep(Shapes.build([], [_wall(5.0)]))
    a = Scanner(QUIET, np.random.default_rng(0)).angles_body
    expect = 5.0 / np.cos(a)
    inside = (np.abs(a) < math.atan2(20.0, 5.0)) & (expect <= 30.0)
    assert np.all(np.isfinite(ranges[inside]))
    assert np.max(np.abs(ranges[inside] - expect[inside])) < 0.06  # 6 sigma of 0.01 m noise
    assert np.all(np.isnan(ranges[~inside & (np.abs(a) > math.atan2(20.0, 5.0) + 0.01)]))


def test_nearer_shape_hides_the_farther_one() -> None:
    ranges = _sweep(Shapes.build([(5.0, 0.0, 0.5)], [_wall(10.0)]))
    a = Scanner(QUIET, np.random.default_rng(0)).angles_body
    ahead = int(np.argmin(np.abs(a)))
    assert ranges[ahead] == pytest.approx(4.5, abs=0.05)
    off = int(np.argmin(np.abs(a - math.radians(20))))
    assert ranges[off] == pytest.approx(10.0 / math.cos(a[off]), abs=0.05)


def test_rectangle_hull_faces_the_sensor() -> None:
    hull = polygon_segments(rectangle_corners(12.0, 0.0, math.pi / 2, 2.0, 0.9))  # broadside on
    ranges = _sweep(Shapes.build([], [hull]))
    ahead = int(np.argmin(np.abs(Scanner(QUIET, np.random.default_rng(0)).angles_body)))
    assert ranges[ahead] == pytest.approx(12.0 - 0.45, abs=0.05)


@pytest.mark.parametrize(("bearing_deg", "seen"), [(134.0, True), (-134.0, True), (137.0, False), (-140.0, False)])
def test_field_of_view_edges(bearing_deg: float, seen: bool) -> None:
    b = math.radians(bearing_deg)
    ranges = _sweep(Shapes.build([(8.0 * math.cos(b), 8.0 * math.sin(b), 0.1)], []))
    assert bool(np.isfinite(ranges).any()) is seen


def test_out_of_range_is_nan() -> None:
    ranges = _sweep(Shapes.build([(31.0, 0.0, 0.5)], [_wall(40.0)]))
    assert np.all(np.isnan(ranges))
    near = _sweep(Shapes.build([(0.5, 0.0, 0.48)], []), LidarSettings(range_min_m=0.04, scan_dropout_prob=0.0,
                                                                       spray_clutter_per_sweep=0.0))
    ahead = int(np.argmin(np.abs(Scanner(QUIET, np.random.default_rng(0)).angles_body)))
    assert np.isnan(near[ahead])  # 0.02 m: under range_min_m
    assert np.nanmin(near) >= 0.04


def test_dropout_rate_matches_its_probability() -> None:
    s = QUIET.model_copy(update={"scan_dropout_prob": 0.3})
    shapes = Shapes.build([], [_wall(5.0)])
    scanner = Scanner(s, np.random.default_rng(7))
    lit = np.isfinite(_sweep(shapes))
    dropped = [np.mean(np.isnan(scanner.sweep(0, 0, 0, 0, shapes).ranges_m[lit])) for _ in range(20)]
    n = int(lit.sum()) * 20
    assert abs(float(np.mean(dropped)) - 0.3) < 4 * math.sqrt(0.3 * 0.7 / n)


def test_spray_clutter_only_with_spray() -> None:
    s = LidarSettings(scan_dropout_prob=0.0, spray_clutter_per_sweep=4.0)
    empty = Shapes.build([], [])
    calm = Scanner(s, np.random.default_rng(3))
    assert all(np.all(np.isnan(calm.sweep(0, 0, 0, 0, empty, 0.0).ranges_m)) for _ in range(50))
    storm = Scanner(s, np.random.default_rng(3))
    counts = [int(np.isfinite(storm.sweep(0, 0, 0, 0, empty, 1.0).ranges_m).sum()) for _ in range(200)]
    assert abs(float(np.mean(counts)) - 4.0) < 4 * math.sqrt(4.0 / 200) + 0.1  # Poisson(4), few repeats
    r = storm.sweep(0, 0, 0, 0, empty, 3.0).ranges_m
    assert np.nanmax(r) <= s.spray_range_m  # spray is close to the hull


def test_world_spray_level_follows_the_weather() -> None:
    assert World(apply_preset(_sim(), "calm")).spray_level() == 0.0
    assert World(apply_preset(_sim(), "moderate")).spray_level() == 0.0
    assert World(apply_preset(_sim(), "storm")).spray_level() == pytest.approx(1.0, rel=0.01)
    assert World(apply_preset(_sim(), "rough")).spray_level() > 1.0


def test_world_scan_sees_a_configured_buoy_and_the_target() -> None:
    s = _sim(target={"scenario": "line"}, obstacles=[{"kind": "buoy", "x_m": 6.0, "y_m": 6.0}],
                    lidar={"scan_dropout_prob": 0.0})
    w = World(apply_preset(s, "calm"))
    scan = w.scan()
    a, r = scan.angles_rad(), scan.ranges_m
    buoy = int(np.argmin(np.abs(a - math.pi / 4)))
    assert r[buoy] == pytest.approx(math.hypot(6, 6) - 0.4, abs=0.05)
    ahead = int(np.argmin(np.abs(a)))
    assert r[ahead] == pytest.approx(15.0 - 1.0, abs=0.05)  # the target's stern (2 m hull)


def test_same_seed_same_scans_and_one_sweep_per_period() -> None:
    s = apply_preset(_sim(target={"scenario": "slalom"}), "storm")
    a, b = World(s, seed=4), World(s, seed=4)
    for _ in range(10):
        sa, sb = a.scan(), b.scan()
        np.testing.assert_array_equal(sa.ranges_m, sb.ranges_m)
        assert a.scan() is sa  # cached within the sweep period
        for w in (a, b):
            w.step(Thrust(20.0, 20.0), 1.0 / 30.0)
    assert a.scan().t_s > 0.0


def test_reading_the_scan_changes_no_other_stream() -> None:
    s = _sim(target={"scenario": "line", "distractors": 2})
    a, b = World(s, seed=1), World(s, seed=1)
    for _ in range(5):
        a.scan()
        assert a.lidar() == b.lidar() and a.imu() == b.imu()
        for w in (a, b):
            w.step(Thrust(10.0, 12.0), 0.05)
    assert a.usv == b.usv
