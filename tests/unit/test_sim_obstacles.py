"""Obstacles and vessels in the world: settings, truth for the 3D view, the scan in NavState, the picture."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from usvdash.config import Settings, SimSettings, load_settings
from usvdash.errors import ConfigError
from usvdash.presets import apply_preset
from usvdash.sim import World
from usvdash.sim.backend import SimBackend
from usvdash.sim.clearance import circle_clearance, polygon_clearance
from usvdash.sim.scan import rectangle_corners
from usvdash.types import Thrust


def _sim(**fields: object) -> SimSettings:
    return SimSettings.model_validate(fields)


@pytest.mark.parametrize(("item", "field"), [
    ({"kind": "rock", "x_m": 1, "y_m": 2}, "sim.obstacles.0"),
    ({"kind": "buoy", "x_m": 1, "y_m": 2, "radius_m": -1.0}, "sim.obstacles.0.buoy.radius_m"),
    ({"kind": "buoy", "y_m": 2}, "sim.obstacles.0.buoy.x_m"),
    ({"kind": "moored", "x_m": 1, "y_m": 2, "beam_m": 0}, "sim.obstacles.0.moored.beam_m"),
    ({"kind": "polyline", "points_m": [[0, 0]]}, "sim.obstacles.0.polyline.points_m"),
    ({"kind": "polyline", "points_m": [[0, 0], [0, 0]]}, "points_m[0] and points_m[1] coincide"),
])
def test_bad_obstacles_name_the_field(item: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        load_settings(None, **{"sim.obstacles": [item]})


def test_bad_vessel_and_lidar_settings_name_the_field() -> None:
    with pytest.raises(ConfigError, match=r"sim.vessels.0.speed_m_s"):
        load_settings(None, **{"sim.vessels": [{"x_m": 0, "y_m": 0, "psi_rad": 0, "speed_m_s": -1}]})
    with pytest.raises(ConfigError, match=r"sim.lidar.beams"):
        load_settings(None, **{"sim.lidar.beams": 2})
    with pytest.raises(ConfigError, match=r"range_min_m must be < range_max_m"):
        load_settings(None, **{"sim.lidar.range_min_m": 31.0})


def test_clearance_geometry() -> None:
    a = rectangle_corners(0.0, 0.0, 0.0, 2.0, 1.0)
    assert polygon_clearance(a, rectangle_corners(4.0, 0.0, 0.0, 2.0, 1.0)) == pytest.approx(2.0)
    assert polygon_clearance(a, rectangle_corners(1.5, 0.2, 0.7, 2.0, 1.0)) == 0.0
    assert polygon_clearance(a, rectangle_corners(0.0, 3.0, math.pi / 2, 2.0, 1.0)) == pytest.approx(1.5)
    assert circle_clearance(a, 0.0, 2.0, 0.5) == pytest.approx(1.0)
    assert circle_clearance(a, 0.2, 0.1, 0.1) == 0.0
    assert circle_clearance(a, 3.0, 3.5, 1.0) == pytest.approx(math.hypot(2.0, 3.0) - 1.0)


def test_backend_truth_has_obstacles_and_vessels_as_json() -> None:
    s = Settings(sim=_sim(target={"scenario": "crossing-starboard"},
                                 obstacles=[{"kind": "buoy", "x_m": 5, "y_m": 3},
                                            {"kind": "polyline", "points_m": [[20, 5], [20, 25], [30, 25]]}]))
    backend = SimBackend(s, render=False)
    truth = json.loads(json.dumps(backend.truth()))
    assert [o["kind"] for o in truth["obstacles"]] == ["buoy", "polyline"]
    assert truth["obstacles"][0]["circles"] == [[5.0, 3.0, 0.4]]
    assert len(truth["obstacles"][1]["polygons"]) == 2
    (vessel,) = truth["vessels"]
    assert vessel["rule"] == "crossing-give-way" and vessel["psi_rad"] == pytest.approx(math.pi / 2)
    assert "obstacles" not in backend.poses()  # static: in truth() and obstacles() only
    plain = SimBackend(Settings(), render=False)
    assert "vessels" not in plain.poses() and "obstacles" not in plain.truth()


def test_sim_nav_puts_the_scan_in_navstate() -> None:
    s = Settings(sim=_sim(target={"scenario": "gap"}, lidar={"rate_hz": 20.0}))
    backend = SimBackend(s, render=False)
    nav = backend.nav.read(backend.now_s())
    assert nav.scan is not None and nav.scan.n_beams == 720
    assert nav.age_s("scan") == 0.0
    backend.advance(Thrust(20.0, 20.0), 0.02)
    later = backend.nav.read(backend.now_s())
    assert later.scan is nav.scan and later.age_s("scan") == pytest.approx(0.02)  # one sweep per 50 ms
    backend.advance(Thrust(20.0, 20.0), 0.04)
    assert backend.nav.read(backend.now_s()).scan is not nav.scan


def test_vessels_move_on_their_courses() -> None:
    w = World(_sim(target={"scenario": "line"},
                          vessels=[{"x_m": 10, "y_m": -10, "psi_rad": math.pi / 2, "speed_m_s": 2.0}]))
    w.step(Thrust.zero(), 5.0)
    (v,) = w.vessels
    assert (v.x_m, v.y_m) == pytest.approx((10.0, 0.0), abs=0.05)
    assert w.vessel_rules == [None]


def test_obstacles_are_drawn_where_the_scan_sees_them() -> None:
    """A moored boat, a buoy and a pier box ahead change the picture; nothing else does."""
    base = apply_preset(_sim(target={"scenario": "line", "start_distance_m": 60.0}), "calm")
    empty, world = World(base), World(base.model_copy(update={"obstacles": _sim(obstacles=[
        {"kind": "buoy", "x_m": 8.0, "y_m": 1.5},
        {"kind": "moored", "x_m": 12.0, "y_m": -2.5, "psi_rad": 0.5},
        {"kind": "polyline", "points_m": [[18.0, 4.0], [18.0, 12.0]], "width_m": 2.0},
    ]).obstacles}))
    a, b = empty.render().image, world.render().image
    diff = np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 30
    k = world.intrinsics
    cols = np.nonzero(diff.any(axis=0))[0]
    assert diff.sum() > 200
    # Each obstacle's bearing maps to an image column (right of centre = negative bearing).
    for x, y in ((8.0, 1.5), (12.0, -2.5), (18.0, 4.0)):
        u = k.cx_px - k.fx_px * math.tan(math.atan2(y, x))
        assert np.min(np.abs(cols - u)) < 15
    scan = world.scan()
    seen = scan.angles_rad()[scan.valid()]
    for x, y in ((8.0, 1.5), (12.0, -2.5)):
        assert np.min(np.abs(seen - math.atan2(y, x))) < 0.05
