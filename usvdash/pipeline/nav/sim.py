"""The simulator's navigation sensors as a navigation source: IMU, DVL, GNSS and LiDAR.

Like the simulator's camera source, it only reads the world (the loop owns sim time); the world
is given by the simulator's backend, so this module needs nothing of ``usvdash.sim``.
"""

from __future__ import annotations

import math
import threading
from typing import Any, Protocol

from usvdash.types import DvlReading, ImuReading, LaserScan, LidarReading, NavField, NavState, VehicleState

_FRESH: tuple[tuple[NavField, float], ...] = (
    ("attitude", 0.0), ("speed", 0.0), ("position", 0.0), ("range", 0.0)
)


class SensedWorld(Protocol):
    """What this source needs of ``usvdash.sim.World``."""

    @property
    def t_s(self) -> float: ...

    @property
    def usv(self) -> VehicleState: ...

    def imu(self) -> ImuReading: ...

    def dvl(self) -> DvlReading: ...

    def lidar(self) -> LidarReading: ...

    def scan(self) -> LaserScan: ...


class SimNav:
    """The simulated IMU (attitude, yaw rate), DVL (surge), GNSS (position) and LiDAR (target
    range, obstacle returns and the full planar sweep in ``scan``, aged under ``"scan"``).

    Args:
        world: the simulator world.
        lock: held while reading, if the world is stepped from another thread.
    """

    def __init__(self, *, world: SensedWorld, lock: Any = None) -> None:
        self.world = world
        self._lock = lock if lock is not None else threading.Lock()

    def read(self, now_s: float) -> NavState:
        with self._lock:
            w = self.world
            imu, dvl, lidar, usv, t_s = w.imu(), w.dvl(), w.lidar(), w.usv, w.t_s
            scan = w.scan()
        return NavState(
            t_s=t_s, psi_rad=imu.yaw_rad, r_rad_s=imu.yaw_rate_rad_s, roll_rad=imu.roll_rad,
            pitch_rad=imu.pitch_rad, u_m_s=dvl.u_m_s, stw_m_s=dvl.u_water_m_s,
            sway_water_m_s=dvl.v_water_m_s, sog_m_s=math.hypot(usv.u_m_s, usv.v_m_s),
            x_m=usv.x_m, y_m=usv.y_m, range_m=lidar.range_m, range_bearing_rad=lidar.bearing_rad,
            obstacles=lidar.obstacles, ages_s=(*_FRESH, ("scan", max(0.0, t_s - scan.t_s))), scan=scan,
        )

    def close(self) -> None:
        """Nothing to release."""
