"""LiDAR, IMU and DVL models (MBZIRC-like figures, REFERENCE.md section 3).

Each sensor draws from its own seeded generator, so reading the LiDAR more often does not
change the camera's noise or the gusts: runs stay comparable frame for frame.
"""

from __future__ import annotations

import math

import numpy as np

from usvdash.config import DvlSettings, ImuSettings, LidarSettings
from usvdash.types import DvlReading, ImuReading, LidarReading, VehicleState, wrap_angle


def range_bearing(usv: VehicleState, x_m: float, y_m: float) -> tuple[float, float]:
    """Range and body-frame bearing (+ = left, CCW) from the USV to a world point."""
    dx, dy = x_m - usv.x_m, y_m - usv.y_m
    return math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - usv.psi_rad)


class Lidar:
    """Planar LiDAR: returns inside ``[range_min, range_max]`` and the FOV, Gaussian noise, dropouts."""

    def __init__(self, s: LidarSettings, rng: np.random.Generator) -> None:
        self.s, self.rng = s, rng
        self.half_fov_rad = math.radians(s.fov_deg) / 2.0

    def _detect(self, usv: VehicleState, x_m: float, y_m: float) -> tuple[float, float] | None:
        rng_m, brg = range_bearing(usv, x_m, y_m)
        if not (self.s.range_min_m <= rng_m <= self.s.range_max_m) or abs(brg) > self.half_fov_rad:
            return None
        if self.rng.random() < self.s.dropout_prob:
            return None
        noisy_r = max(self.s.range_min_m, rng_m + self.s.noise_m * float(self.rng.standard_normal()))
        return noisy_r, wrap_angle(brg + self.s.bearing_noise_rad * float(self.rng.standard_normal()))

    def read(self, usv: VehicleState, target_xy: tuple[float, float],
             others_xy: list[tuple[float, float]]) -> LidarReading:
        hit = self._detect(usv, *target_xy)
        obstacles = tuple(o for o in (self._detect(usv, *xy) for xy in others_xy) if o is not None)
        return LidarReading(hit[0] if hit else None, hit[1] if hit else None, obstacles, usv.t_s)


class Imu:
    """Attitude with white noise; yaw rate with a constant bias plus white noise."""

    def __init__(self, s: ImuSettings, rng: np.random.Generator) -> None:
        self.s, self.rng = s, rng

    def read(self, usv: VehicleState) -> ImuReading:
        n = self.rng.standard_normal(4)
        s = self.s
        return ImuReading(
            roll_rad=usv.roll_rad + s.attitude_noise_rad * float(n[0]),
            pitch_rad=usv.pitch_rad + s.attitude_noise_rad * float(n[1]),
            yaw_rad=wrap_angle(usv.psi_rad + s.yaw_noise_rad * float(n[2])),
            yaw_rate_rad_s=usv.r_rad_s + s.yaw_rate_bias_rad_s + s.yaw_rate_noise_rad_s * float(n[3]),
            t_s=usv.t_s,
        )


class Dvl:
    """Surge speed over ground (water-relative surge plus the current's along-bow part) + noise,
    and the water track: surge through the water (the same noise draw) and sway through the
    water (``v``, > 0 to the left) with noise of the same size.

    The sway noise has its own stream (the DVL's generator jumped ahead, which leaves that
    generator untouched), so the surge readings are the same draw for draw as without it.
    """

    def __init__(self, s: DvlSettings, rng: np.random.Generator) -> None:
        self.s, self.rng = s, rng
        jumped = getattr(rng.bit_generator, "jumped", None)  # PCG64 (default_rng) has it
        self.rng_sway = (np.random.Generator(jumped()) if jumped is not None
                         else np.random.default_rng(int(rng.integers(2**63))))

    def read(self, usv: VehicleState, current_m_s: tuple[float, float]) -> DvlReading:
        along = current_m_s[0] * math.cos(usv.psi_rad) + current_m_s[1] * math.sin(usv.psi_rad)
        noise = self.s.noise_m_s * float(self.rng.standard_normal())
        sway = usv.v_m_s + self.s.noise_m_s * float(self.rng_sway.standard_normal())
        return DvlReading(usv.u_m_s + along + noise, usv.t_s, usv.u_m_s + noise, sway)
