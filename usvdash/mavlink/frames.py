"""NED/FRD (MAVLink, ArduPilot) <-> ENU/FLU (usvdash) in one tested place.

MAVLink's world frame is NED (x north, y east, z down) and its body frame FRD (x forward, y
right, z down); yaw is clockwise from north. usvdash's world frame is ENU (x east, y north, z
up), its body frame FLU (x forward, y left, z up), and its heading ``psi`` is counter-clockwise
from east (docs/architecture.md). So:

    x_enu = y_ned,  y_enu = x_ned,  z_enu = -z_ned        (and the same for velocities)
    x_flu = x_frd,  y_flu = -y_frd, z_flu = -z_frd
    psi = wrap(pi/2 - yaw_ned),     r = -yawspeed_frd
    roll_flu = roll_frd  (starboard down in FRD = port up in FLU: the same motion)
    pitch_flu = -pitch_frd  (usvdash's pitch is positive nose-down, MAVLink's nose-up)
    bearing_flu = -bearing_frd  (> 0 to the left)

Every function is its own inverse's partner and returns wrapped angles in (-pi, pi].
"""

from __future__ import annotations

import math

from usvdash.types import wrap_angle

EARTH_RADIUS_M = 6_378_137.0
"""WGS-84 equatorial radius: the local tangent-plane approximation below uses it."""


def ned_to_enu(x_ned: float, y_ned: float, z_ned: float) -> tuple[float, float, float]:
    """A position or velocity from NED to ENU."""
    return (y_ned, x_ned, -z_ned)


def enu_to_ned(x_enu: float, y_enu: float, z_enu: float) -> tuple[float, float, float]:
    """A position or velocity from ENU to NED."""
    return (y_enu, x_enu, -z_enu)


def frd_to_flu(x_frd: float, y_frd: float, z_frd: float) -> tuple[float, float, float]:
    """A body vector from FRD to FLU."""
    return (x_frd, -y_frd, -z_frd)


def flu_to_frd(x_flu: float, y_flu: float, z_flu: float) -> tuple[float, float, float]:
    """A body vector from FLU to FRD."""
    return (x_flu, -y_flu, -z_flu)


def yaw_ned_to_psi(yaw_ned_rad: float) -> float:
    """MAVLink yaw (clockwise from north) to usvdash heading (counter-clockwise from east)."""
    return wrap_angle(math.pi / 2.0 - yaw_ned_rad)


def psi_to_yaw_ned(psi_rad: float) -> float:
    """usvdash heading (CCW from east) to MAVLink yaw (clockwise from north), wrapped."""
    return wrap_angle(math.pi / 2.0 - psi_rad)


def rate_frd_to_flu(rate_frd_rad_s: float) -> float:
    """A yaw (or pitch) rate about FRD's z (y) axis to FLU's: the axis flips, so the sign does."""
    return -rate_frd_rad_s


def attitude_ned_to_flu(roll_ned_rad: float, pitch_ned_rad: float) -> tuple[float, float]:
    """``(roll, pitch)`` of ``ATTITUDE`` as usvdash's (port-up roll > 0, nose-down pitch > 0)."""
    return (wrap_angle(roll_ned_rad), wrap_angle(-pitch_ned_rad))


def attitude_flu_to_ned(roll_rad: float, pitch_rad: float) -> tuple[float, float]:
    """usvdash's ``(roll, pitch)`` as ``ATTITUDE``'s (starboard-down roll > 0, nose-up pitch > 0)."""
    return (wrap_angle(roll_rad), wrap_angle(-pitch_rad))


def bearing_frd_to_flu(bearing_frd_rad: float) -> float:
    """A body bearing clockwise from the bow (MAVLink sectors) to > 0 left of the bow."""
    return wrap_angle(-bearing_frd_rad)


def surge_from_enu(vx_enu_m_s: float, vy_enu_m_s: float, psi_rad: float) -> float:
    """The forward component of a world velocity for a boat heading ``psi``."""
    return vx_enu_m_s * math.cos(psi_rad) + vy_enu_m_s * math.sin(psi_rad)


def latlon_to_local_enu(lat_deg: float, lon_deg: float, lat0_deg: float,
                        lon0_deg: float) -> tuple[float, float]:
    """East and north metres of ``(lat, lon)`` from the origin ``(lat0, lon0)``.

    Equirectangular (local tangent plane): within 0.1% over a few kilometres, which is all a
    tracking run covers.
    """
    north = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return (east, north)


def local_enu_to_latlon(x_m: float, y_m: float, lat0_deg: float,
                        lon0_deg: float) -> tuple[float, float]:
    """The inverse of ``latlon_to_local_enu``."""
    lat = lat0_deg + math.degrees(y_m / EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(x_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    return (lat, lon)
