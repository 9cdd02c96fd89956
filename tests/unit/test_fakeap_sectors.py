"""The fake autopilot's OBSTACLE_DISTANCE from the simulated scan, and back to a LaserScan."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from usvdash.config import SimSettings
from usvdash.fakeap.server import obstacle_sectors
from usvdash.pipeline.nav.mavlink import scan_from_obstacle_distance
from usvdash.sim import World


def test_sectors_hold_the_nearest_return_and_round_trip() -> None:
    s = SimSettings.model_validate({
        "target": {"scenario": "line"}, "lidar": {"scan_dropout_prob": 0.0},
        "obstacles": [{"kind": "buoy", "x_m": 4.0, "y_m": -4.0, "radius_m": 0.5},
                      {"kind": "buoy", "x_m": 6.0, "y_m": -6.0, "radius_m": 0.5}],  # hidden behind
    })
    scan = World(s).scan()
    sectors = obstacle_sectors(scan, 3000)
    assert len(sectors) == 72
    assert sectors[0] == sectors[71] == 65535  # astern: outside the 270 deg field of view
    assert sectors[36] == pytest.approx(1400, abs=5)  # dead ahead: the target's stern at 14 m
    starboard = 36 + 9  # 45 deg clockwise of the bow
    assert sectors[starboard] == pytest.approx(round((math.hypot(4, 4) - 0.5) * 100), abs=5)
    assert sectors[20] == 3001  # looked, nothing there
    msg = SimpleNamespace(distances=sectors, increment=5, increment_f=5.0, angle_offset=-180.0,
                          min_distance=4, max_distance=3000)
    back = scan_from_obstacle_distance(msg, scan.t_s)
    a, r = back.angles_rad(), back.ranges_m
    near = np.nanargmin(r)
    assert math.degrees(a[near]) == pytest.approx(-45.0)  # starboard: < 0 here
    assert r[near] == pytest.approx(math.hypot(4, 4) - 0.5, abs=0.05)
    seen = np.degrees(a[back.valid()])
    assert np.all((np.abs(seen) <= 5.0) | (np.abs(seen + 45.0) <= 5.0))  # the target and the near buoy only
