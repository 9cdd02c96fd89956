"""What the page's chart needs beyond the poses: its frame (local metres or latitude/longitude), the
datum, the base map, the autopilot's fence and the target's uncertainty ellipse.

With a navigation source that knows the globe (``GeoReferenced``: a MAVLink autopilot) and no
simulator, the chart draws in latitude and longitude: the boat where ``GLOBAL_POSITION_INT`` puts
it, the local-frame shapes (trails, keep-in, target) placed round the EKF origin. In the simulator it
draws local metres; ``sim.datum_latlon_deg`` is still given, for the recording's map topics.
"""

from __future__ import annotations

import math

from usvdash.config import Settings
from usvdash.mavlink.fence import AutopilotFence
from usvdash.payloads import ChartInfo, EllipseView, FenceCircle, FencePayload
from usvdash.pipeline.guidance import GuidanceOutput
from usvdash.pipeline.nav.base import GeoReferenced
from usvdash.types import NavState


def geo_source(nav: object, simulated: bool) -> GeoReferenced | None:
    """The navigation source as a ``GeoReferenced`` one, or None (the simulator draws metres)."""
    return nav if not simulated and isinstance(nav, GeoReferenced) else None


def chart_info(settings: Settings, geo: GeoReferenced | None, *, camera_hfov_rad: float | None) -> ChartInfo:
    """The chart's slow-changing part of the status."""
    api = settings.api
    if geo is None:
        return ChartInfo(standoff_m=settings.pipeline.guidance.standoff_m, camera_hfov_rad=camera_hfov_rad,
                         crs="local", datum_latlon_deg=settings.sim.datum_latlon_deg)
    fence = geo.fence()
    return ChartInfo(standoff_m=settings.pipeline.guidance.standoff_m, camera_hfov_rad=camera_hfov_rad,
                     crs="latlon", datum_latlon_deg=geo.datum_latlon_deg(), tiles_url=api.chart_tiles,
                     tiles_attribution=api.chart_tiles_attribution,
                     fence=fence_payload(fence) if fence is not None else None)


def fence_payload(f: AutopilotFence) -> FencePayload:
    return FencePayload(
        enabled=f.enabled,
        inclusions_deg=[list(p) for p in f.inclusions_deg],
        exclusions_deg=[list(p) for p in f.exclusions_deg],
        circles=[FenceCircle(lat_deg=c.lat_deg, lon_deg=c.lon_deg, radius_m=c.radius_m, inclusion=c.inclusion)
                 for c in f.circles],
    )


def target_uncertainty(nav: NavState | None, g: GuidanceOutput | None) -> EllipseView | None:
    """The target filter's one-sigma ellipse round its estimate: ``range_sigma`` along the line of
    sight and ``range * bearing_sigma`` across it (the small-angle image of the bearing's spread)."""
    if nav is None or g is None or g.range_m is None or g.bearing_rad is None \
            or g.range_sigma_m is None or g.bearing_sigma_rad is None:
        return None
    along, across = g.range_sigma_m, g.range_m * g.bearing_sigma_rad
    axis = math.atan2(math.sin(nav.psi_rad + g.bearing_rad), math.cos(nav.psi_rad + g.bearing_rad))
    if not all(math.isfinite(v) for v in (along, across, axis)):
        return None
    return EllipseView(along_m=along, across_m=across, axis_rad=axis)
