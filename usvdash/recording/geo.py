"""The chart's shapes as Foxglove map topics: ``foxglove.LocationFix`` and ``foxglove.GeoJSON``.

Foxglove's Map panel draws a ``LocationFix`` (latitude, longitude, a covariance ellipse) and any
``GeoJSON``. usvdash's world is local metres (x east, y north); a boat's position goes on the globe
as the autopilot reported it (``Telemetry.usv_latlon_deg``, GLOBAL_POSITION_INT) where there is
one, else round the datum (``ChartInfo.datum_latlon_deg``: the EKF origin on a boat,
``sim.datum_latlon_deg`` in the simulator) with the tangent plane of ``usvdash.mavlink.frames``.
GeoJSON positions are ``[longitude, latitude]`` (RFC 7946).
"""

from __future__ import annotations

import json
import math
from typing import Any

from usvdash.mavlink.frames import local_enu_to_latlon
from usvdash.payloads import EllipseView, FencePayload, KeepInPayload

COVARIANCE_UNKNOWN, COVARIANCE_APPROXIMATED = 0, 1
CIRCLE_POINTS = 48

_TIME = {"type": "object", "title": "time",
         "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}}

LOCATION_FIX: dict[str, Any] = {
    "title": "foxglove.LocationFix",
    "description": "A navigation satellite fix for any Global Navigation Satellite System",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "latitude": {"type": "number"},
        "longitude": {"type": "number"},
        "altitude": {"type": "number"},
        "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9},
        "position_covariance_type": {"title": "foxglove.PositionCovarianceType", "type": "integer",
                                     "oneOf": [{"title": t, "const": i} for i, t in enumerate(
                                         ("UNKNOWN", "APPROXIMATED", "DIAGONAL_KNOWN", "KNOWN"))]},
        "color": {"type": "object", "title": "foxglove.Color",
                  "properties": {k: {"type": "number"} for k in ("r", "g", "b", "a")}},
    },
}

GEOJSON: dict[str, Any] = {
    "title": "foxglove.GeoJSON",
    "description": "GeoJSON data for annotating maps",
    "type": "object",
    "properties": {"geojson": {"type": "string"}},
}


def location_fix(stamp: dict[str, int], frame_id: str, latlon: tuple[float, float],
                 ellipse: EllipseView | None = None) -> dict[str, Any]:
    """A ``LocationFix`` at ``latlon``; ``ellipse`` (one sigma, east/north) as its covariance (ENU)."""
    cov = [0.0] * 9
    kind = COVARIANCE_UNKNOWN
    if ellipse is not None:
        c, s = math.cos(ellipse.axis_rad), math.sin(ellipse.axis_rad)
        a2, b2 = ellipse.along_m**2, ellipse.across_m**2
        cov[0] = c * c * a2 + s * s * b2      # east-east
        cov[1] = cov[3] = c * s * (a2 - b2)   # east-north
        cov[4] = s * s * a2 + c * c * b2      # north-north
        kind = COVARIANCE_APPROXIMATED
    return {"timestamp": stamp, "frame_id": frame_id, "latitude": latlon[0], "longitude": latlon[1],
            "altitude": 0.0, "position_covariance": cov, "position_covariance_type": kind}


def _lonlat(x_m: float, y_m: float, datum: tuple[float, float]) -> list[float]:
    lat, lon = local_enu_to_latlon(x_m, y_m, *datum)
    return [lon, lat]


def _circle(lat: float, lon: float, radius_m: float) -> list[list[float]]:
    ring = [_lonlat(radius_m * math.cos(a), radius_m * math.sin(a), (lat, lon))
            for a in (2 * math.pi * i / CIRCLE_POINTS for i in range(CIRCLE_POINTS))]
    return [*ring, ring[0]]


def _feature(rings: list[list[list[float]]], name: str) -> dict[str, Any]:
    return {"type": "Feature", "properties": {"name": name},
            "geometry": {"type": "Polygon", "coordinates": rings}}


def areas_geojson(keep_in: KeepInPayload | None, fence: FencePayload | None,
                  datum: tuple[float, float] | None) -> str:
    """The keep-in area (needs the datum) and the autopilot's enabled fence as a FeatureCollection."""
    features: list[dict[str, Any]] = []
    if keep_in is not None and datum is not None:
        if keep_in.rings_m:
            features.append(_feature([[_lonlat(x, y, datum) for x, y in ring] for ring in keep_in.rings_m],
                                     "keep-in"))
        if keep_in.max_distance_m is not None and keep_in.start_m is not None:
            lat, lon = local_enu_to_latlon(*keep_in.start_m, *datum)
            features.append(_feature([_circle(lat, lon, keep_in.max_distance_m)], "keep-in distance"))
    if fence is not None and fence.enabled:
        for ring in fence.inclusions_deg:
            features.append(_feature([[[lon, lat] for lat, lon in [*ring, ring[0]]]], "autopilot fence"))
        for ring in fence.exclusions_deg:
            features.append(_feature([[[lon, lat] for lat, lon in [*ring, ring[0]]]], "autopilot fence exclusion"))
        for c in fence.circles:
            features.append(_feature([_circle(c.lat_deg, c.lon_deg, c.radius_m)],
                                     "autopilot fence" if c.inclusion else "autopilot fence exclusion"))
    return json.dumps({"type": "FeatureCollection", "features": features}, separators=(",", ":"))
