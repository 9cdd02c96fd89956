"""LiDAR, IMU, DVL: ranges, fields of view, signs, noise, dropouts, seeding."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from usvdash.config import LidarSettings, SimSettings
from usvdash.sim import World
from usvdash.sim.sensors import Lidar
from usvdash.types import ImuReading, VehicleState


def _lidar(**kw: Any) -> Lidar:
    return Lidar(LidarSettings(**kw), np.random.default_rng(0))


def test_lidar_range_bearing_and_sign() -> None:
    lidar = _lidar(noise_m=0.0, bearing_noise_rad=0.0, dropout_prob=0.0)
    usv = VehicleState(psi_rad=0.0)
    left = lidar.read(usv, (10.0, 10.0), [])
    assert left.range_m == pytest.approx(math.hypot(10, 10)) and left.bearing_rad == pytest.approx(math.pi / 4)
    right = lidar.read(usv, (10.0, -10.0), [])
    assert right.bearing_rad == pytest.approx(-math.pi / 4)  # starboard = negative
    north = lidar.read(VehicleState(psi_rad=math.pi / 2), (0.0, 12.0), [])
    assert north.bearing_rad == pytest.approx(0.0, abs=1e-12)


def test_lidar_limits_and_dropouts() -> None:
    lidar = _lidar(dropout_prob=0.0, fov_deg=180.0)
    usv = VehicleState()
    assert lidar.read(usv, (31.0, 0.0), []).range_m is None  # beyond R_max
    assert lidar.read(usv, (-5.0, 0.5), []).range_m is None  # behind, outside the FOV
    obstacles = lidar.read(usv, (5.0, 0.0), [(8.0, 2.0), (50.0, 0.0)]).obstacles
    assert len(obstacles) == 1 and obstacles[0][0] == pytest.approx(math.hypot(8, 2), abs=0.05)
    always_drop = _lidar(dropout_prob=1.0)
    assert always_drop.read(usv, (5.0, 0.0), []).range_m is None
    some = _lidar(dropout_prob=0.3)
    hits = [some.read(usv, (5.0, 0.0), []).range_m is not None for _ in range(2000)]
    assert np.mean(hits) == pytest.approx(0.7, abs=0.04)


def test_lidar_noise_has_the_set_sigma() -> None:
    lidar = _lidar(noise_m=0.05, dropout_prob=0.0)
    rs = np.array([lidar.read(VehicleState(), (20.0, 0.0), []).range_m for _ in range(3000)], dtype=float)
    assert np.std(rs) == pytest.approx(0.05, rel=0.1) and np.mean(rs) == pytest.approx(20.0, abs=0.01)


def test_world_sensors_see_the_target_and_are_seeded() -> None:
    a, b = World(SimSettings(), seed=9), World(SimSettings(), seed=9)
    for w in (a, b):
        w.step(w.applied_thrust, 1.0)
    la, lb = a.lidar(), b.lidar()
    assert la == lb
    assert la.range_m is None or la.range_m == pytest.approx(
        math.hypot(a.target.x_m - a.usv.x_m, a.target.y_m - a.usv.y_m), abs=0.1)
    assert a.imu() == b.imu() and a.dvl() == b.dvl()
    # Reading one sensor does not disturb another's stream.
    c = World(SimSettings(), seed=9)
    c.step(c.applied_thrust, 1.0)
    for _ in range(5):
        c.lidar()
    assert c.imu() == _imu_after(9)


def _imu_after(seed: int) -> ImuReading:
    w = World(SimSettings(), seed=seed)
    w.step(w.applied_thrust, 1.0)
    return w.imu()


def test_world_lidar_scans_at_its_rate() -> None:
    world = World(SimSettings.model_validate({"lidar": {"rate_hz": 10.0, "noise_m": 0.05}}), seed=1)
    first = world.lidar()
    world.step(world.applied_thrust, 0.05)
    assert world.lidar() is first  # half a scan period later: the same scan
    world.step(world.applied_thrust, 0.05)
    assert world.lidar().t_s == pytest.approx(0.1)


def test_imu_bias_and_noise() -> None:
    s = SimSettings.model_validate({"imu": {"yaw_rate_bias_rad_s": 0.01, "yaw_rate_noise_rad_s": 0.001}})
    world = World(s)
    rates = [world.imu().yaw_rate_rad_s for _ in range(500)]
    assert np.mean(rates) == pytest.approx(0.01, abs=2e-4)
    assert np.std(rates) == pytest.approx(0.001, rel=0.15)


def test_dvl_water_track_is_surge_through_the_water() -> None:
    """Bottom track adds the along-bow current; water track does not (same noise draw)."""
    import numpy as np

    from usvdash.config import DvlSettings
    from usvdash.sim.sensors import Dvl
    from usvdash.types import VehicleState

    dvl = Dvl(DvlSettings(noise_m_s=0.0), np.random.default_rng(0))
    reading = dvl.read(VehicleState(psi_rad=0.0, u_m_s=1.2), (0.3, 0.0))
    assert reading.u_m_s == 1.5 and reading.u_water_m_s == 1.2
