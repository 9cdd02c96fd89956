"""The chart's frame, base map and uncertainty (usvdash.chart_view, usvdash.tiles), the page's CSP
with tiles, and the recording's map topics (usvdash.recording.geo)."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvdash.api.middleware.security_headers import PAGE_CSP, page_csp
from usvdash.chart_view import chart_info, geo_source, target_uncertainty
from usvdash.config import Settings
from usvdash.mavlink.fence import AutopilotFence, FenceCircle
from usvdash.mavlink.frames import latlon_to_local_enu, local_enu_to_latlon
from usvdash.payloads import EllipseView, KeepInPayload
from usvdash.pipeline.guidance import GuidanceOutput
from usvdash.recording.geo import areas_geojson, location_fix
from usvdash.tiles import tile_origin
from usvdash.types import NavState

OSM = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"


class Geo:
    """A GeoReferenced navigation source (what MavlinkNav answers), without a link."""

    def latlon_deg(self) -> tuple[float, float] | None:
        return (47.0, 8.0)

    def datum_latlon_deg(self) -> tuple[float, float] | None:
        return (46.9, 7.9)

    def fence(self) -> AutopilotFence | None:
        return AutopilotFence(True, 2, circles=(FenceCircle(47.0, 8.0, 50.0, True),))


def test_the_simulator_draws_metres_and_a_geo_source_latitude_longitude() -> None:
    s = Settings.model_validate({"api": {"chart_tiles": OSM, "chart_tiles_attribution": "(c) OpenStreetMap"}})
    assert geo_source(Geo(), simulated=True) is None and geo_source(object(), simulated=False) is None
    local = chart_info(s, None, camera_hfov_rad=1.0)
    assert local.crs == "local" and local.tiles_url is None and local.datum_latlon_deg == s.sim.datum_latlon_deg
    geo = chart_info(s, geo_source(Geo(), simulated=False), camera_hfov_rad=1.0)
    assert geo.crs == "latlon" and geo.datum_latlon_deg == (46.9, 7.9) and geo.tiles_url == OSM
    assert geo.fence is not None and geo.fence.circles[0].radius_m == 50.0


def test_tile_templates_are_checked_and_only_their_origin_is_allowed() -> None:
    assert tile_origin(OSM) == "https://tile.openstreetmap.org"
    for bad, why in (("ftp://x/{z}/{x}/{y}", "http"), ("https://{s}.tile.org/{z}/{x}/{y}.png", "placeholders"),
                     ("https://tile.org/{z}/{x}.png", "{y} missing")):
        with pytest.raises(ValueError, match=why):
            tile_origin(bad)
    with pytest.raises(ValueError, match="api.chart_tiles"):
        Settings.model_validate({"api": {"chart_tiles": "tiles/{z}/{x}/{y}.png"}})
    assert page_csp(None) == PAGE_CSP and "img-src 'self' data: blob:;" in PAGE_CSP
    assert "img-src 'self' data: blob: https://tile.openstreetmap.org;" in page_csp(tile_origin(OSM))


def test_the_uncertainty_is_range_sigma_along_and_range_times_bearing_sigma_across() -> None:
    nav = NavState(t_s=0.0, psi_rad=math.pi / 2, x_m=0.0, y_m=0.0)
    g = GuidanceOutput(None, "track", bearing_rad=0.1, range_m=20.0, bearing_sigma_rad=0.01, range_sigma_m=0.3)
    e = target_uncertainty(nav, g)
    assert e is not None
    assert e.along_m == pytest.approx(0.3) and e.across_m == pytest.approx(0.2)
    assert e.axis_rad == pytest.approx(math.pi / 2 + 0.1)
    assert target_uncertainty(nav, GuidanceOutput(None, "track", bearing_rad=0.1, range_m=20.0)) is None


@given(st.floats(0.01, 10), st.floats(0.01, 10), st.floats(-math.pi, math.pi))
def test_the_location_fix_covariance_is_the_ellipse(a: float, b: float, axis: float) -> None:
    fix = location_fix({"sec": 1, "nsec": 0}, "target", (47.0, 8.0), EllipseView(along_m=a, across_m=b, axis_rad=axis))
    c = fix["position_covariance"]
    # along the axis the variance is a^2, across it b^2 (the covariance rotated back)
    u = (math.cos(axis), math.sin(axis))
    v = (-math.sin(axis), math.cos(axis))
    def quad(w: tuple[float, float]) -> float:
        return c[0] * w[0] ** 2 + 2 * c[1] * w[0] * w[1] + c[4] * w[1] ** 2
    assert quad(u) == pytest.approx(a * a, rel=1e-9) and quad(v) == pytest.approx(b * b, rel=1e-9)
    assert fix["position_covariance_type"] == 1 and c[1] == c[3]


def test_the_areas_are_geojson_in_longitude_latitude_round_the_datum() -> None:
    datum = (52.1, 4.1)
    ring = [(0.0, 0.0), (100.0, 0.0), (100.0, 50.0), (0.0, 0.0)]
    keep = KeepInPayload(rings_m=[ring], max_distance_m=30.0, start_m=(10.0, 10.0), margin_m=2.0)
    doc = json.loads(areas_geojson(keep, None, datum))
    polygon, circle = doc["features"]
    lon, lat = polygon["geometry"]["coordinates"][0][1]
    assert latlon_to_local_enu(lat, lon, *datum) == pytest.approx((100.0, 0.0), abs=1e-6)
    centre = local_enu_to_latlon(10.0, 10.0, *datum)
    for lon, lat in circle["geometry"]["coordinates"][0]:
        x, y = latlon_to_local_enu(lat, lon, *centre)
        assert math.hypot(x, y) == pytest.approx(30.0, rel=1e-3)
    assert json.loads(areas_geojson(keep, None, None))["features"] == []  # no datum, no keep-in on the globe
