"""The autopilot's EKF origin: the point ``LOCAL_POSITION_NED`` is measured from.

A ``GLOBAL_POSITION_INT`` can stand in for a missing ``LOCAL_POSITION_NED`` only when measured
from the same point. ArduPilot says where that is in ``GPS_GLOBAL_ORIGIN``, and in
``HOME_POSITION`` (home's latitude and longitude with its local x, y). Rover sends both once
its EKF has an origin, about 20 s after boot in SITL; before that GLOBAL_POSITION_INT reads
lat = lon = 0 and HOME_POSITION has NaN x, y. Neither is ever taken as an origin: until the
origin is known, the global fallback gives no position at all.
"""

from __future__ import annotations

import math
import time

from usvdash.mavlink import frames
from usvdash.mavlink.link import CommandTimeout, MavlinkLink, Message

MSG_GPS_GLOBAL_ORIGIN = 49
MSG_HOME_POSITION = 242


def valid_latlon(lat_deg: float, lon_deg: float) -> bool:
    """A real position: finite, on the globe, and not the (0, 0) an autopilot sends before a fix."""
    return (math.isfinite(lat_deg) and math.isfinite(lon_deg) and abs(lat_deg) <= 90.0
            and abs(lon_deg) <= 180.0 and not (lat_deg == 0.0 and lon_deg == 0.0))


def origin_from_home(lat_deg: float, lon_deg: float, x_north_m: float,
                     y_east_m: float) -> tuple[float, float] | None:
    """The EKF origin from home's position and its local NED offset; None when either is unknown."""
    if not (valid_latlon(lat_deg, lon_deg) and math.isfinite(x_north_m) and math.isfinite(y_east_m)):
        return None
    return frames.local_enu_to_latlon(-y_east_m, -x_north_m, lat_deg, lon_deg)


class EkfOrigin:
    """Tracks the EKF origin from the link and asks for it (``MAV_CMD_REQUEST_MESSAGE``) while unknown.

    Args:
        link: the autopilot's link.
        ask_every_s: how often to ask while the origin is unknown.
    """

    def __init__(self, link: MavlinkLink, *, ask_every_s: float = 2.0) -> None:
        self.link = link
        self.ask_every_s = ask_every_s
        self.latlon_deg: tuple[float, float] | None = None
        self.source = ""
        self._asked_at_s = -math.inf
        self._generation = link.generation
        link.add_listener(self._on_message)

    def tick(self, now_mono_s: float | None = None) -> None:
        """Forget the origin on a new connection; ask for it while unknown."""
        now = time.monotonic() if now_mono_s is None else now_mono_s
        if self.link.generation != self._generation:
            self._generation, self.latlon_deg, self.source = self.link.generation, None, ""
        if self.latlon_deg is not None or now - self._asked_at_s < self.ask_every_s:
            return
        self._asked_at_s = now
        request = self.link.mavlink.MAV_CMD_REQUEST_MESSAGE
        for msg_id in (MSG_GPS_GLOBAL_ORIGIN, MSG_HOME_POSITION):
            try:
                self.link.command(request, msg_id, timeout_s=0.5)
            except CommandTimeout:
                return

    def local_enu(self, lat_deg: float, lon_deg: float) -> tuple[float, float] | None:
        """East and north metres of ``(lat, lon)`` from the origin; None without one or a fix."""
        origin = self.latlon_deg
        if origin is None or not valid_latlon(lat_deg, lon_deg):
            return None
        return frames.latlon_to_local_enu(lat_deg, lon_deg, *origin)

    def _on_message(self, msg: Message) -> None:
        kind = msg.get_type()
        if kind == "GPS_GLOBAL_ORIGIN":
            lat, lon = msg.latitude * 1e-7, msg.longitude * 1e-7
            if valid_latlon(lat, lon):
                self.latlon_deg, self.source = (lat, lon), "GPS_GLOBAL_ORIGIN"
        elif kind == "HOME_POSITION" and self.source != "GPS_GLOBAL_ORIGIN":
            got = origin_from_home(msg.latitude * 1e-7, msg.longitude * 1e-7, float(msg.x), float(msg.y))
            if got is not None:
                self.latlon_deg, self.source = got, "HOME_POSITION"

    def close(self) -> None:
        self.link.remove_listener(self._on_message)
