"""Guidance: attitude-compensated bearing, sign conventions, LiDAR gating, coast/search/hold."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.config import GuidanceSettings
from usvdash.errors import UnknownNameError
from usvdash.pipeline.guidance import Guidance, RangeFix, bearing_pixel_x, pixel_bearing
from usvdash.pipeline.speed_laws import SpeedInput, paper_speed, speed_law, standoff_speed
from usvdash.types import (
    Box,
    CameraIntrinsics,
    DvlReading,
    ImuReading,
    LidarReading,
    NavState,
    TrackResult,
)

K = CameraIntrinsics.from_hfov(640, 480, 60.0)
IMU = ImuReading(0.0, 0.0, 0.5, 0.0)
DVL = DvlReading(1.0)
NO_LIDAR = LidarReading(None, None)


def _nav(lidar: LidarReading) -> NavState:
    return NavState.from_readings(IMU, DVL, lidar)


def box_at(cx: float, cy: float = 240.0) -> TrackResult:
    return TrackResult(Box(cx - 20, cy - 10, 40, 20), 0.9, True)


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def test_bearing_sign_and_level_formula() -> None:
    assert pixel_bearing(320.0, 240.0, K) == 0.0
    assert pixel_bearing(500.0, 240.0, K) < 0 < pixel_bearing(100.0, 240.0, K)
    assert pixel_bearing(500.0, 100.0, K) == pytest.approx(-math.atan((500 - 320) / K.fx_px))


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 640.0), st.floats(0.0, 480.0), st.floats(-0.3, 0.3), st.floats(-0.2, 0.2),
       st.sampled_from([(), (-0.3, 0.1, 0.0, 0.0, 0.0)]))
def test_bearing_pixel_x_undoes_pixel_bearing(x: float, y: float, roll: float, pitch: float,
                                               dist: tuple[float, ...]) -> None:
    k = CameraIntrinsics(640, 480, 500.0, 505.0, 330.0, 235.0, dist)
    bearing = pixel_bearing(x, y, k, roll, pitch)
    found = bearing_pixel_x(bearing, y, k, roll, pitch)
    assert found is not None and pixel_bearing(found, y, k, roll, pitch) == pytest.approx(bearing, abs=1e-4)
    edge = pixel_bearing(0.0, y, k, roll, pitch)
    assert bearing_pixel_x(edge + 0.01, y, k, roll, pitch) is None  # left of the frame
    assert bearing_pixel_x(math.nan, y, k) is None


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-0.45, 0.45), st.floats(-0.05, 0.05), st.floats(-0.25, 0.25), st.floats(-0.2, 0.2)
)
def test_attitude_compensation_recovers_level_bearing(
    bearing: float, elevation: float, roll: float, pitch: float
) -> None:
    """A ray at a known level-frame bearing, seen through a rolled and pitched camera."""
    level = np.array([
        math.cos(elevation) * math.cos(bearing), math.cos(elevation) * math.sin(bearing),
        math.sin(elevation),
    ])
    body = (rot_y(pitch) @ rot_x(roll)).T @ level  # level -> body (FLU)
    assert body[0] > 0
    x = K.cx_px - K.fx_px * body[1] / body[0]
    y = K.cy_px - K.fy_px * body[2] / body[0]
    assert pixel_bearing(x, y, K, roll, pitch) == pytest.approx(bearing, abs=1e-9)


def test_track_mode_setpoint_is_yaw_plus_bearing() -> None:
    g = Guidance(GuidanceSettings(), K)
    out = g.update(box_at(480.0), _nav(LidarReading(12.0, -0.25)), 0.0)
    assert out.mode == "track"
    assert out.bearing_rad is not None and out.bearing_rad < 0
    assert out.setpoint is not None
    assert out.setpoint.psi_rad == pytest.approx(0.5 + out.bearing_rad)
    assert out.heading_error_rad == pytest.approx(out.bearing_rad)
    assert out.pixel_error_px == (160.0, 0.0)
    assert out.range_m == pytest.approx(12.0, abs=0.1) and out.range_error_m == pytest.approx(4.0, abs=0.1)


def test_lidar_return_outside_the_gate_is_not_the_target() -> None:
    g = Guidance(GuidanceSettings(lidar_gate_rad=0.1), K)
    out = g.update(box_at(320.0), _nav(LidarReading(5.0, 1.2)), 0.0)  # a distractor to port
    assert out.range_m is None
    assert out.setpoint is not None and out.setpoint.u_m_s == pytest.approx(2.0)  # unknown range: u_max


def test_hold_before_any_target() -> None:
    out = Guidance(GuidanceSettings(), K).update(None, _nav(NO_LIDAR), 0.0)
    assert out.mode == "hold" and out.setpoint is None


def test_coast_then_search_then_hold() -> None:
    s = GuidanceSettings(coast_s=2.0, search_s=3.0, search_speed_m_s=0.3, search_turn_rad=0.5)
    g = Guidance(s, K)
    t = 0.0
    for _ in range(30):  # 1 s of a target drifting right (world bearing decreasing)
        out = g.update(box_at(330.0 + 60 * t), _nav(LidarReading(10.0 - t, None)), t)
        t += 1 / 30
    assert out.mode == "track" and out.setpoint is not None
    last_psi = out.setpoint.psi_rad
    modes: list[tuple[float, str]] = []
    psis: list[float | None] = []
    while t < 7.0:
        out = g.update(TrackResult(None, 0.0, False), _nav(NO_LIDAR), t)
        modes.append((round(t, 2), out.mode))
        psis.append(None if out.setpoint is None else out.setpoint.psi_rad)
        t += 1 / 30
    by_mode = {m: [tt for tt, mm in modes if mm == m] for m in ("coast", "search", "hold")}
    assert by_mode["coast"][0] < 1.1 and by_mode["coast"][-1] == pytest.approx(3.0, abs=0.05)
    assert by_mode["search"][0] == pytest.approx(3.0, abs=0.05)
    assert by_mode["search"][-1] == pytest.approx(6.0, abs=0.05)
    assert by_mode["hold"][0] == pytest.approx(6.0, abs=0.05) and psis[-1] is None
    coast_psi, search_psi = psis[len(by_mode["coast"]) - 1], psis[len(by_mode["coast"])]
    assert psis[0] is not None and coast_psi is not None and search_psi is not None
    assert psis[0] < last_psi  # coast keeps turning the way the target moved (right)
    assert search_psi < coast_psi  # search turns further to the last side


def test_reset_forgets_the_target() -> None:
    g = Guidance(GuidanceSettings(), K)
    g.update(box_at(320.0), _nav(NO_LIDAR), 0.0)
    g.reset()
    assert g.update(None, _nav(NO_LIDAR), 0.1).mode == "hold"


def test_bad_box_counts_as_missed_frame() -> None:
    g = Guidance(GuidanceSettings(), K)
    g.update(box_at(320.0), _nav(NO_LIDAR), 0.0)
    out = g.update(TrackResult(Box(float("nan"), 0, 10, 10), 0.5, True), _nav(NO_LIDAR), 0.1)
    assert out.mode == "coast"


S = GuidanceSettings(standoff_m=8.0, u_max_m_s=2.0, k_range_1_s=0.3)


def test_standoff_law_holds_the_distance() -> None:
    # At the stand-off, the target moving away at 0.8 m/s and we at 0.8 m/s: u = 0.8, no more.
    assert standoff_speed(S, SpeedInput(8.0, 0.0, 0.8, 0.0)) == pytest.approx(0.8)
    # too close: back off, but no faster than u_min (default -0.5 m/s); u_min = 0 stops instead
    assert standoff_speed(S, SpeedInput(3.0, -0.2, 0.5, 0.0)) == pytest.approx(-0.5)
    no_reverse = S.model_copy(update={"u_min_m_s": 0.0})
    assert standoff_speed(no_reverse, SpeedInput(3.0, -0.2, 0.5, 0.0)) == 0.0
    assert standoff_speed(S, SpeedInput(7.5, -0.2, 0.5, 0.0)) == pytest.approx(0.3 * -0.5 + 0.3)
    assert standoff_speed(S, SpeedInput(12.0, 0.0, 0.0, 0.0)) == pytest.approx(1.2)
    assert standoff_speed(S, SpeedInput(12.0, 0.0, 0.0, math.pi / 2)) == pytest.approx(0.0, abs=1e-12)
    assert standoff_speed(S, SpeedInput(40.0, 0.0, 1.0, 0.0)) == 2.0  # beyond R_max


def test_paper_law_pitfall_full_speed_at_standoff() -> None:
    assert paper_speed(S, SpeedInput(8.0, 0.0, 0.8, 0.0)) == pytest.approx(2.0)
    assert paper_speed(S, SpeedInput(4.0, 0.0, 0.8, 0.0)) == pytest.approx(1.0)
    with pytest.raises(UnknownNameError, match="choose one of: paper, standoff"):
        speed_law("bang")


def test_camera_offset_against_the_lidar_is_learned_and_removed() -> None:
    """A box centre 0.02 rad off the LiDAR's return (a hull seen at an angle): after 15 s at 30 Hz
    the setpoint points along the LiDAR bearing; without a return the offset is held."""
    g = Guidance(GuidanceSettings(), K)
    x_px = 360.0
    cam = pixel_bearing(x_px, 240.0, K)
    lidar = LidarReading(8.0, cam - 0.02)
    out = None
    for k in range(450):
        out = g.update(box_at(x_px), _nav(lidar), k / 30.0)
    assert g.camera_offset_rad == pytest.approx(0.02, abs=0.001)
    assert out is not None and out.setpoint is not None
    assert out.setpoint.psi_rad == pytest.approx(0.5 + cam - 0.02, abs=0.001)
    held = g.update(box_at(x_px), _nav(NO_LIDAR), 15.0)
    assert g.camera_offset_rad == pytest.approx(0.02, abs=0.001)
    assert held.setpoint is not None and held.setpoint.psi_rad == pytest.approx(0.5 + cam - 0.02, abs=0.001)


def test_setpoint_heading_is_the_filtered_compass() -> None:
    """Compass noise 0.005 rad, gyro still: the setpoint varies ~5x less than the compass."""
    rng = np.random.default_rng(0)
    g = Guidance(GuidanceSettings(), K)
    psi_d = []
    for k in range(600):
        imu = ImuReading(0.0, 0.0, 0.5 + 0.005 * float(rng.standard_normal()), 0.0)
        out = g.update(box_at(320.0), NavState.from_readings(imu, DVL, NO_LIDAR), k / 30.0)
        assert out.setpoint is not None
        psi_d.append(out.setpoint.psi_rad)
    assert float(np.std(psi_d[300:])) < 0.2 * 0.005
    assert float(np.mean(psi_d[300:])) == pytest.approx(0.5, abs=0.001)


def _tracked_for_1s(g: Guidance) -> float:
    """One second of a target dead ahead at 12 m (the compass says 0.5 rad); returns the time."""
    t = 0.0
    for _ in range(30):
        g.update(box_at(320.0), _nav(LidarReading(12.0, 0.0)), t)
        t += 1 / 30
    return t


def test_range_sensor_track_steers_while_the_camera_has_lost_the_target() -> None:
    g = Guidance(GuidanceSettings(coast_s=2.0), K)
    t = _tracked_for_1s(g)
    modes = []
    for _ in range(300):  # 10 s out of the camera's view, the range sensor's track 0.15 rad to port
        fix = RangeFix(t - 0.02, 12.5, 0.5 + 0.15)
        out = g.update(None, _nav(NO_LIDAR), t, range_fix=fix)
        modes.append(out.mode)
        t += 1 / 30
    assert set(modes) == {"range"}, "well past coast_s, the range sensor's track keeps guidance going"
    assert out.ranged and out.setpoint is not None
    assert out.bearing_rad == pytest.approx(0.15, abs=0.01)
    assert out.setpoint.psi_rad == pytest.approx(0.65, abs=0.01)  # the bow is turned back to it
    assert out.range_m == pytest.approx(12.5, abs=0.1)
    # the range fixes stop: a normal coast on the filter from the last one, then search
    out = g.update(None, _nav(NO_LIDAR), t)
    assert out.mode == "coast" and out.ranged
    out = g.update(None, _nav(NO_LIDAR), t + 2.5)
    assert out.mode == "search" and not out.ranged


def test_a_blind_detour_keeps_the_coast_going_past_coast_s() -> None:
    g = Guidance(GuidanceSettings(coast_s=2.0, search_s=3.0), K)
    t = _tracked_for_1s(g)
    modes = []
    for _ in range(240):  # 8 s out of the camera's view while the avoidance layer goes round a pier,
        # its prediction of the target's place turning to port (its own motion, not ours)
        fix = RangeFix(t - 0.02, 12.0, 0.5 + 0.02 * (t - 1.0))
        out = g.update(None, _nav(NO_LIDAR), t, detour=fix)
        modes.append((out.mode, out.detoured))
        t += 1 / 30
    assert set(modes) == {("coast", True)}
    assert out.setpoint is not None and not out.ranged
    assert out.setpoint.psi_rad == pytest.approx(0.5 + 0.02 * (t - 1.0), abs=0.02)  # the filter followed it
    # a stale prediction is not used: the plain lost plan, from the loss 8 s ago (past coast_s + search_s)
    assert g.update(None, _nav(NO_LIDAR), t, detour=RangeFix(t - 1.0, 12.0, 0.6)).mode == "hold"
    out = g.update(None, _nav(NO_LIDAR), t)  # the detour is over, the camera still off the target
    assert out.mode == "hold" and out.setpoint is None and not out.detoured


@pytest.mark.parametrize(
    ("fix_range_m", "fix_bearing_rad", "fix_age_s"),
    [(7.0, 0.5, 0.0),      # 5 m nearer than the filter's 12 m: another object (a pier before it)
     (12.0, 0.5 + 0.4, 0.0),  # 0.4 rad off the filter's bearing (gate 0.2)
     (12.0, 0.5, 1.0)],       # a second old
)
def test_range_fix_not_where_the_filter_expects_is_not_used(
    fix_range_m: float, fix_bearing_rad: float, fix_age_s: float
) -> None:
    g = Guidance(GuidanceSettings(coast_s=2.0), K)
    t = _tracked_for_1s(g)
    out = g.update(None, _nav(NO_LIDAR), t, range_fix=RangeFix(t - fix_age_s, fix_range_m, fix_bearing_rad))
    assert out.mode == "coast" and not out.ranged


def test_range_fix_before_the_camera_ever_saw_the_target_is_ignored() -> None:
    out = Guidance(GuidanceSettings(), K).update(None, _nav(NO_LIDAR), 0.0, range_fix=RangeFix(0.0, 10.0, 0.5))
    assert out.mode == "hold" and out.setpoint is None
