"""Health: what the supervisor's gate needs of the newest perceived frame, aged to a control period."""

from __future__ import annotations

import math

from usvdash.control.supervisor import TrackingHealth
from usvdash.pipeline.perception import Perceived
from usvdash.types import NavState


def tracking_health(latest: Perceived | None, now_s: float, nav: NavState | None,
                    camera_hz: float) -> TrackingHealth:
    """The tracking health the gate decides on at ``now_s`` (the frame's age and time lost grow with it)."""
    if latest is None:
        return TrackingHealth("none", None, 0.0, 0, camera_hz)
    age_s = max(0.0, now_s - latest.stamp_s)
    lost_for_s = latest.lost_for_s + age_s if latest.verdict == "lost" else 0.0
    g = latest.guidance
    return TrackingHealth(latest.verdict, age_s, lost_for_s, latest.confirmed_frames, camera_hz,
                          range_tracked=g.ranged, detouring=g.detoured,
                          target_xy_m=target_estimate_m(nav, latest))


def target_estimate_m(nav: NavState | None, latest: Perceived | None) -> tuple[float, float] | None:
    """The target's estimated position (local frame, m) from guidance's range and bearing and the
    boat's position now; None without a position or a range."""
    g = latest.guidance if latest is not None else None
    if nav is None or nav.x_m is None or nav.y_m is None or g is None or g.range_m is None \
            or g.bearing_rad is None or latest is None or latest.verdict == "none":
        return None
    a = nav.psi_rad + g.bearing_rad
    x, y = nav.x_m + g.range_m * math.cos(a), nav.y_m + g.range_m * math.sin(a)
    return (x, y) if math.isfinite(x) and math.isfinite(y) else None
