"""NED/FRD <-> ENU/FLU: the one place (usvdash.mavlink.frames), by properties and known values."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvdash.control.actuators.mavlink import steady_rate
from usvdash.mavlink import frames
from usvdash.types import wrap_angle

finite = st.floats(-1e4, 1e4, allow_nan=False)
angle = st.floats(-50.0, 50.0, allow_nan=False)


def close_angle(a: float, b: float, tol: float = 1e-9) -> bool:
    return abs(wrap_angle(a - b)) <= tol


@given(finite, finite, finite)
def test_ned_enu_round_trip_and_axes(x: float, y: float, z: float) -> None:
    e = frames.ned_to_enu(x, y, z)
    assert e == (y, x, -z)  # east = NED y, north = NED x, up = -down
    assert frames.enu_to_ned(*e) == (x, y, z)


@given(finite, finite, finite)
def test_frd_flu_round_trip_and_axes(x: float, y: float, z: float) -> None:
    b = frames.frd_to_flu(x, y, z)
    assert b == (x, -y, -z)
    assert frames.flu_to_frd(*b) == (x, y, z)


@given(angle)
def test_heading_round_trip_is_wrapped(yaw: float) -> None:
    psi = frames.yaw_ned_to_psi(yaw)
    assert -math.pi < psi <= math.pi
    back = frames.psi_to_yaw_ned(psi)
    assert -math.pi < back <= math.pi
    assert close_angle(back, yaw)


@pytest.mark.parametrize(("yaw_deg", "psi_deg"), [(0, 90), (90, 0), (180, -90), (-90, 180), (45, 45)])
def test_heading_known_values(yaw_deg: float, psi_deg: float) -> None:
    """North is psi = 90 deg, east is 0, and yaw grows clockwise while psi grows anticlockwise."""
    assert close_angle(frames.yaw_ned_to_psi(math.radians(yaw_deg)), math.radians(psi_deg))


@given(st.floats(-3.0, 3.0, allow_nan=False), st.floats(-3.0, 3.0, allow_nan=False))
def test_attitude_round_trip(roll: float, pitch: float) -> None:
    flu = frames.attitude_ned_to_flu(roll, pitch)
    assert close_angle(flu[0], roll) and close_angle(flu[1], -pitch)  # nose-up is negative here
    back = frames.attitude_flu_to_ned(*flu)
    assert close_angle(back[0], roll) and close_angle(back[1], pitch)


@given(st.floats(-5.0, 5.0, allow_nan=False))
def test_rates_and_bearings_flip_sign(value: float) -> None:
    assert frames.rate_frd_to_flu(value) == -value
    assert close_angle(frames.bearing_frd_to_flu(value), -value)
    assert -math.pi < frames.bearing_frd_to_flu(value) <= math.pi


def test_a_turn_to_starboard_is_a_negative_yaw_rate_here() -> None:
    # ArduPilot yawspeed > 0 turns clockwise (to the right): usvdash's r < 0 (right is negative)
    assert frames.rate_frd_to_flu(0.3) == pytest.approx(-0.3)
    # an obstacle 30 degrees to starboard (FRD bearing +30 deg) has a negative body bearing
    assert frames.bearing_frd_to_flu(math.radians(30)) == pytest.approx(-math.radians(30))


@given(st.floats(-math.pi, math.pi), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_surge_is_the_velocity_along_the_heading(psi: float, u: float, v: float) -> None:
    ve = u * math.cos(psi) - v * math.sin(psi)
    vn = u * math.sin(psi) + v * math.cos(psi)
    assert frames.surge_from_enu(ve, vn, psi) == pytest.approx(u, abs=1e-9)


@given(st.floats(-2000.0, 2000.0), st.floats(-2000.0, 2000.0), st.floats(-60.0, 60.0),
       st.floats(-179.0, 179.0))
def test_local_plane_round_trip(x: float, y: float, lat0: float, lon0: float) -> None:
    lat, lon = frames.local_enu_to_latlon(x, y, lat0, lon0)
    back = frames.latlon_to_local_enu(lat, lon, lat0, lon0)
    assert back[0] == pytest.approx(x, abs=1e-6) and back[1] == pytest.approx(y, abs=1e-6)


def test_one_degree_of_latitude_is_about_111_km() -> None:
    east, north = frames.latlon_to_local_enu(48.0, 8.0, 47.0, 8.0)
    assert east == pytest.approx(0.0) and north == pytest.approx(111_319.5, rel=1e-4)


@given(st.floats(-200.0, 200.0), st.floats(0.1, 50.0), st.floats(0.0, 100.0))
def test_steady_rate_inverts_the_drag_law(force: float, lin: float, quad: float) -> None:
    x = steady_rate(force, lin, quad)
    assert lin * x + quad * abs(x) * x == pytest.approx(force, abs=1e-6)
    assert math.copysign(1.0, x) == math.copysign(1.0, force) or x == 0.0
