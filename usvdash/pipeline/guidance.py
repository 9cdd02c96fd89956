"""Guidance: a tracked box (+ IMU, LiDAR, DVL) -> a heading and surge setpoint, with a lost-target plan.

Bearing of the box centre ``(x, y)``, attitude-compensated (REFERENCE.md 4). Camera axes are x right,
y down, z forward; in the body frame (x forward, y left, z up) the ray is

    v_b = [1, -(x - cx) / fx, -(y - cy) / fy]
    v_l = Ry(pitch) Rx(roll) v_b                    (to the level frame; ZYX angles, port-up roll > 0,
                                                     nose-down pitch > 0, as the simulator's IMU)
    bearing = atan2(v_l[1], v_l[0])                 (> 0 to the left: right of centre is NEGATIVE)

Heading setpoint ``psi_d = wrap(psi_hat + bearing - b_cam)``, with ``psi_hat`` the IMU heading
averaged over the gyro (``usvdash.control.heading_filter``, the same filter the controllers run, so
the heading noise does not enter the heading error twice) and ``b_cam`` the camera's bearing offset
against the range sensor: a box centre is not the target's middle when the hull is seen at an angle
(a crabbing target in a cross wind, seen 0.16 rad off its stern, put the box centre 0.013 rad off
the hull's middle in the storm trial), nor is a camera mounted exactly on the bow's axis. While the
range sensor's return lies within ``lidar_gate_rad`` of the camera bearing (it is the target),

    b_cam += dt / (offset_tau_s + dt) (bearing_camera - bearing_range_sensor - b_cam),  |b_cam| <= gate / 2

and without a return it is held. The world bearing ``psi_hat + bearing - b_cam`` and the range feed
a constant-velocity Kalman filter (``target_filter``). Modes:

- ``track``: the tracker has the target this frame.
- ``range``: the camera has lost the target (a detour turned it out of the view), but the range
  sensor still tracks the same boat (``RangeFix``: the avoidance layer's LiDAR track of the target,
  kept by the track's identity): the filter is fed the track's bearing and range, and steers as in
  ``track``, turning the bow back until the camera sees the target again. How long the supervisor
  lets this drive is ``safety.range_follow_s``.
- ``coast``: lost (and no range fix) for <= ``coast_s`` since the last fix of either sensor: the
  filter's prediction steers, at the speed law's speed. Also while a ``detour`` fix is given (the
  avoidance layer's way round an obstacle, a pier between us and the target, has the camera off the
  target): the filter follows that fix, the target's last seen place moved on at its velocity
  (``detoured``; how long the supervisor lets this drive is ``safety.detour_coast_s``).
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
from scipy.optimize import brentq

from usvdash.config import GuidanceSettings
from usvdash.control.heading_filter import HeadingFilter, heading_filter_rad_s
from usvdash.pipeline.speed_laws import SpeedInput, speed_law
from usvdash.pipeline.target_filter import TargetFilter
from usvdash.types import CameraIntrinsics, NavState, Setpoint, TrackResult, wrap_angle

GuidanceMode = Literal["track", "coast", "search", "hold", "range"]

RANGE_FIX_MAX_AGE_S = 0.25
"""A range-sensor fix older than this (s) is not used (a LiDAR sweep comes every 0.03-0.1 s)."""

RANGE_FIX_GATE_M = 2.0
RANGE_FIX_GATE_FRACTION = 0.25
"""A range-sensor fix more than ``max(2 m, 25 %)`` off the filter's range (or ``lidar_gate_rad``
off its bearing) is not the boat the filter has followed: it is not used."""

OFFSET_TAU_S = 3.0
"""Time constant of the camera-vs-range-sensor bearing offset (``b_cam``)."""


@dataclass(frozen=True)
class RangeFix:
    """The range sensor's own track of the followed boat: where it is, seen from us, at ``t_s``.

    ``bearing_world_rad`` is ENU (the heading's frame); ``range_m`` is to the middle of its
    returns; ``radius_m`` their half-extent; ``moving``: the track moves (a boat under way, not
    a pier end that took over the track of a boat it hid).
    """

    t_s: float
    range_m: float
    bearing_world_rad: float
    radius_m: float = 0.0
    moving: bool = True

    def fresh(self, t_s: float) -> bool:
        """Whether this fix may feed the filter at ``t_s`` (finite, not from the future, recent)."""
        return (math.isfinite(self.range_m) and math.isfinite(self.bearing_world_rad)
                and -RANGE_FIX_MAX_AGE_S <= t_s - self.t_s <= RANGE_FIX_MAX_AGE_S)


@dataclass(frozen=True)
class GuidanceOutput:
    """One guidance decision. ``setpoint`` None means hold (zero thrust).

    ``bearing_rad``: body-frame bearing of the target (> 0 left); ``pixel_error_px``: box centre
    minus principal point (x right, y down); ``heading_error_rad``: ``wrap(psi_d - yaw)``;
    ``range_error_m``: ``range - standoff``; ``ranged``: the range sensor's track of the target
    feeds the filter (mode ``range``, or ``coast`` within ``coast_s`` of its last fix);
    ``detoured``: coasting through a detour (mode ``coast``, the avoidance layer going round).
    """

    setpoint: Setpoint | None
    mode: GuidanceMode
    bearing_rad: float | None = None
    pixel_error_px: tuple[float, float] | None = None
    heading_error_rad: float | None = None
    range_m: float | None = None
    range_error_m: float | None = None
    ranged: bool = False
    detoured: bool = False
    bearing_sigma_rad: float | None = None
    """One sigma of the target filter's world bearing (the chart's uncertainty ellipse)."""
    range_sigma_m: float | None = None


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


def bearing_pixel_x(
    bearing_rad: float, y_px: float, intrinsics: CameraIntrinsics, roll_rad: float = 0.0,
    pitch_rad: float = 0.0,
) -> float | None:
    """The column on row ``y_px`` whose ``pixel_bearing`` is ``bearing_rad`` (body frame), or None
    when that bearing lies outside the frame: ``pixel_bearing`` solved for x (it falls with x)."""
    def gap(x_px: float) -> float:
        return wrap_angle(pixel_bearing(x_px, y_px, intrinsics, roll_rad, pitch_rad) - bearing_rad)

    left, right = gap(0.0), gap(float(intrinsics.width_px))
    if not (math.isfinite(bearing_rad) and left >= 0.0 >= right):
        return None
    return float(brentq(gap, 0.0, float(intrinsics.width_px), xtol=0.01))


class Guidance:
    """Stateful guidance: call ``update`` once per camera frame (or per missed frame with None)."""

    def __init__(
        self,
        settings: GuidanceSettings,
        intrinsics: CameraIntrinsics | None = None,
        *,
        heading_filter_w_rad_s: float | None = None,
        offset_tau_s: float = OFFSET_TAU_S,
    ) -> None:
        self.settings = settings
        self.intrinsics = intrinsics
        self.heading = HeadingFilter(heading_filter_rad_s() if heading_filter_w_rad_s is None
                                     else heading_filter_w_rad_s)
        self.offset_tau_s = offset_tau_s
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
        self.heading.reset()
        self._last_seen_s: float | None = None
        self._last_fix_s: float | None = None  # the camera's or the range sensor's
        self._last_fix_ranged = False  # that last fix was the range sensor's
        self._last_side = 1.0
        self._t_prev_s: float | None = None
        self.camera_offset_rad = 0.0
        """``b_cam``: camera bearing minus the range sensor's, low-passed (0 until a return)."""

    def update(
        self,
        track: TrackResult | None,
        nav: NavState,
        t_s: float,
        intrinsics: CameraIntrinsics | None = None,
        range_fix: RangeFix | None = None,
        detour: RangeFix | None = None,
    ) -> GuidanceOutput:
        """One step. ``track`` None (or not ok) counts as a missed frame.

        ``intrinsics`` are the frame's own (its size and calibration); by default the ones given
        at construction. ``range_fix``: the range sensor's track of the target, used only while
        the camera has no box, and only once the camera has seen the target. ``detour``: where the
        target should be while the avoidance layer's way round an obstacle has the camera off it
        (used like ``range_fix``, but as a coast: it is a prediction, not a sighting).
        """
        s = self.settings
        intrinsics = intrinsics or self.intrinsics
        if intrinsics is None:
            raise ValueError("guidance needs the frame's intrinsics (none given at construction)")
        dt_s = -1.0 if self._t_prev_s is None else t_s - self._t_prev_s
        self._t_prev_s = t_s
        yaw, _ = self.heading.update(nav.psi_rad, nav.r_rad_s, dt_s)
        box = track.box if (track is not None and track.ok) else None
        if box is not None and not (box.is_finite() and box.w > 0 and box.h > 0):
            box = None
        pixel_error: tuple[float, float] | None = None
        detoured = False
        fix = range_fix if box is None and self._last_seen_s is not None and self._range_fix_agrees(range_fix, t_s) \
            else None
        if box is not None:
            cx, cy = box.center
            pixel_error = (cx - intrinsics.cx_px, cy - intrinsics.cy_px)
            bearing = pixel_bearing(cx, cy, intrinsics, nav.roll_rad, nav.pitch_rad)
            range_m = self._lidar_range(nav, bearing)
            if range_m is not None and nav.range_bearing_rad is not None and dt_s > 0:
                off = wrap_angle(bearing - nav.range_bearing_rad) - self.camera_offset_rad
                lim = 0.5 * s.lidar_gate_rad
                self.camera_offset_rad = max(-lim, min(lim, self.camera_offset_rad
                                                       + dt_s / (self.offset_tau_s + dt_s) * off))
            bearing = wrap_angle(bearing - self.camera_offset_rad)
            self.filter.update(t_s, wrap_angle(yaw + bearing), range_m)
            self._last_seen_s = self._last_fix_s = t_s
            self._last_fix_ranged = False
            self._last_side = 1.0 if bearing >= 0 else -1.0
            mode: GuidanceMode = "track"
        elif fix is not None:
            self.filter.update(t_s, fix.bearing_world_rad, fix.range_m)
            self._last_fix_s = t_s
            self._last_fix_ranged = True
            self._last_side = 1.0 if wrap_angle(fix.bearing_world_rad - yaw) >= 0 else -1.0
            mode = "range"
        elif detour is not None and self._last_fix_s is not None and detour.fresh(t_s):
            self.filter.update(t_s, detour.bearing_world_rad, detour.range_m)
            mode, detoured = "coast", True
        else:
            if self._last_fix_s is None or not self.filter.initialised:
                return GuidanceOutput(None, "hold")
            predicted = self.filter.estimate(t_s)
            assert predicted is not None
            body = wrap_angle(predicted.bearing_world_rad - yaw)
            self.filter.update(t_s, None, self._lidar_range(nav, body))
            lost_s = t_s - self._last_fix_s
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
            ranged=self._last_fix_ranged and (mode == "range" or (mode == "coast" and not detoured)),
            detoured=detoured,
            bearing_sigma_rad=est.bearing_sigma_rad,
            range_sigma_m=est.range_sigma_m,
        )

    def follow_range_fix(self, fix: RangeFix, t_s: float) -> None:
        """Start the filter again from the range sensor's track: the camera's box was found on
        something else, so the filter (fed by that box) no longer knows where the target is."""
        self.filter.reset()
        self.filter.update(fix.t_s, fix.bearing_world_rad, fix.range_m)
        self.filter.update(t_s, None, None)

    def _range_fix_agrees(self, fix: RangeFix | None, t_s: float) -> bool:
        """Whether ``fix`` is fresh and where the filter expects the target."""
        est = self.filter.estimate(t_s)
        if fix is None or est is None or not fix.fresh(t_s):
            return False
        if abs(wrap_angle(fix.bearing_world_rad - est.bearing_world_rad)) > self.settings.lidar_gate_rad:
            return False
        if est.range_m is None:
            return True
        return abs(fix.range_m - est.range_m) <= max(RANGE_FIX_GATE_M, RANGE_FIX_GATE_FRACTION * est.range_m)

    def _lidar_range(self, nav: NavState, bearing_body_rad: float) -> float | None:
        """The range return if it is the target (within the gate of the camera bearing)."""
        if nav.range_m is None or not math.isfinite(nav.range_m):
            return None
        if nav.range_bearing_rad is None:
            return nav.range_m
        if abs(wrap_angle(nav.range_bearing_rad - bearing_body_rad)) > self.settings.lidar_gate_rad:
            return None
        return nav.range_m
