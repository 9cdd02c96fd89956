"""Guidance: a tracked box (+ IMU, LiDAR, DVL) -> a heading and surge setpoint, with a lost-target plan.

Bearing of the box centre ``(x, y)``, attitude-compensated (REFERENCE.md 4). Camera axes are x right,
y down, z forward; in the body frame (x forward, y left, z up) the ray is

    v_b = [1, -(x - cx) / fx, -(y - cy) / fy]
    v_l = Ry(pitch) Rx(roll) v_b                    (to the level frame; ZYX angles, port-up roll > 0,
                                                     nose-down pitch > 0, as the simulator's IMU)
    bearing = atan2(v_l[1], v_l[0])                 (> 0 to the left: right of centre is NEGATIVE)

Heading setpoint ``psi_d = wrap(yaw_imu + bearing)``. The world bearing ``yaw + bearing`` and the
range (the range sensor, when its return lies within ``lidar_gate_rad`` of the camera bearing) feed a
constant-velocity Kalman filter (``target_filter``). Modes:

- ``track``: the tracker has the target this frame.
- ``coast``: lost for <= ``coast_s``: the filter's prediction steers, at the speed law's speed.
- ``search``: then for ``search_s``: turn to ``last bearing + search_turn_rad`` toward the side the
  target was last seen, at ``search_speed_m_s``.
- ``hold``: then (or before any target was seen): no setpoint, zero thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from usvdash.config import GuidanceSettings
from usvdash.pipeline.speed_laws import SpeedInput, speed_law
from usvdash.pipeline.target_filter import TargetFilter
from usvdash.types import CameraIntrinsics, NavState, Setpoint, TrackResult, wrap_angle

GuidanceMode = Literal["track", "coast", "search", "hold"]


@dataclass(frozen=True)
class GuidanceOutput:
    """One guidance decision. ``setpoint`` None means hold (zero thrust).

    ``bearing_rad``: body-frame bearing of the target (> 0 left); ``pixel_error_px``: box centre
    minus principal point (x right, y down); ``heading_error_rad``: ``wrap(psi_d - yaw)``;
    ``range_error_m``: ``range - standoff``.
    """

    setpoint: Setpoint | None
    mode: GuidanceMode
    bearing_rad: float | None = None
    pixel_error_px: tuple[float, float] | None = None
    heading_error_rad: float | None = None
    range_m: float | None = None
    range_error_m: float | None = None


def pixel_bearing(
    x_px: float, y_px: float, intrinsics: CameraIntrinsics, roll_rad: float = 0.0,
    pitch_rad: float = 0.0,
) -> float:
    """Body-frame bearing (rad, > 0 left of the bow) of pixel ``(x, y)``, levelled by roll/pitch.

    With distortion coefficients the pixel is first undistorted (``cv2.undistortPoints``).
    """
    fwd = 1.0
    if intrinsics.dist_coeffs:
        k = np.array([[intrinsics.fx_px, 0, intrinsics.cx_px], [0, intrinsics.fy_px, intrinsics.cy_px],
                      [0, 0, 1]], dtype=np.float64)
        pts = cv2.undistortPoints(np.array([[[x_px, y_px]]], np.float64), k,
                                  np.array(intrinsics.dist_coeffs, np.float64))
        right, down = float(pts[0, 0, 0]), float(pts[0, 0, 1])
    else:
        right = (x_px - intrinsics.cx_px) / intrinsics.fx_px
        down = (y_px - intrinsics.cy_px) / intrinsics.fy_px
    left, up = -right, -down
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    left, up = cr * left - sr * up, sr * left + cr * up  # Rx(roll)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    fwd = cp * fwd + sp * up  # Ry(pitch), first row
    return math.atan2(left, fwd)


class Guidance:
    """Stateful guidance: call ``update`` once per camera frame (or per missed frame with None)."""

    def __init__(self, settings: GuidanceSettings, intrinsics: CameraIntrinsics | None = None) -> None:
        self.settings = settings
        self.intrinsics = intrinsics
        self._speed = speed_law(settings.speed_law)
        self.filter = TargetFilter(
            bearing_sigma_rad=settings.bearing_sigma_rad,
            bearing_accel_rad_s2=settings.bearing_accel_rad_s2,
            range_sigma_m=settings.range_sigma_m,
            range_accel_m_s2=settings.range_accel_m_s2,
        )
        self.reset()

    def reset(self) -> None:
        """Forget the target (a new selection starts from hold)."""
        self.filter.reset()
        self._last_seen_s: float | None = None
        self._last_side = 1.0

    def update(
        self,
        track: TrackResult | None,
        nav: NavState,
        t_s: float,
        intrinsics: CameraIntrinsics | None = None,
    ) -> GuidanceOutput:
        """One step. ``track`` None (or not ok) counts as a missed frame.

        ``intrinsics`` are the frame's own (its size and calibration); by default the ones given
        at construction.
        """
        s = self.settings
        intrinsics = intrinsics or self.intrinsics
        if intrinsics is None:
            raise ValueError("guidance needs the frame's intrinsics (none given at construction)")
        yaw = nav.psi_rad
        box = track.box if (track is not None and track.ok) else None
        if box is not None and not (box.is_finite() and box.w > 0 and box.h > 0):
            box = None
        pixel_error: tuple[float, float] | None = None
        if box is not None:
            cx, cy = box.center
            pixel_error = (cx - intrinsics.cx_px, cy - intrinsics.cy_px)
            bearing = pixel_bearing(cx, cy, intrinsics, nav.roll_rad, nav.pitch_rad)
            self.filter.update(t_s, wrap_angle(yaw + bearing), self._lidar_range(nav, bearing))
            self._last_seen_s = t_s
            self._last_side = 1.0 if bearing >= 0 else -1.0
            mode: GuidanceMode = "track"
        else:
            if self._last_seen_s is None or not self.filter.initialised:
                return GuidanceOutput(None, "hold")
            predicted = self.filter.estimate(t_s)
            assert predicted is not None
            body = wrap_angle(predicted.bearing_world_rad - yaw)
            self.filter.update(t_s, None, self._lidar_range(nav, body))
            lost_s = t_s - self._last_seen_s
            if lost_s <= s.coast_s:
                mode = "coast"
            elif lost_s <= s.coast_s + s.search_s:
                mode = "search"
            else:
                return GuidanceOutput(None, "hold")
        est = self.filter.estimate(t_s)
        assert est is not None
        bearing_body = wrap_angle(est.bearing_world_rad - yaw) if box is None else bearing
        range_m = est.range_m
        range_error = None if range_m is None else range_m - s.standoff_m
        if mode == "search":
            psi_d = wrap_angle(est.bearing_world_rad + self._last_side * s.search_turn_rad)
            setpoint = Setpoint(psi_d, s.search_speed_m_s)
        else:
            psi_d = wrap_angle(yaw + bearing_body)
            u_d = self._speed(
                s, SpeedInput(range_m, est.range_rate_m_s, nav.u_m_s, bearing_body)
            )
            setpoint = Setpoint(psi_d, u_d)
        return GuidanceOutput(
            setpoint=setpoint,
            mode=mode,
            bearing_rad=bearing_body,
            pixel_error_px=pixel_error,
            heading_error_rad=wrap_angle(setpoint.psi_rad - yaw),
            range_m=range_m,
            range_error_m=range_error,
        )

    def _lidar_range(self, nav: NavState, bearing_body_rad: float) -> float | None:
        """The range return if it is the target (within the gate of the camera bearing)."""
        if nav.range_m is None or not math.isfinite(nav.range_m):
            return None
        if nav.range_bearing_rad is None:
            return nav.range_m
        if abs(wrap_angle(nav.range_bearing_rad - bearing_body_rad)) > self.settings.lidar_gate_rad:
            return None
        return nav.range_m
