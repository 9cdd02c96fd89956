"""The avoidance decision as the page, the 3D view and the recording see it (``payloads.AvoidanceView``).

Everything is put in the body frame here (x forward, y left), so the page draws it without a pose.
A sweep is thinned to at most ``MAX_BEAMS`` groups (the nearest return of each) and converted once
per sweep, however often the control loop publishes.
"""

from __future__ import annotations

import math

import numpy as np

from usvdash.payloads import AvoidanceView, ScanView, TrackView
from usvdash.pipeline.avoidance.decision import AvoidanceDecision
from usvdash.types import LaserScan, NavState, Setpoint, wrap_angle

MAX_BEAMS = 240
MAX_DETOUR_POINTS = 40


def scan_view(scan: LaserScan, max_beams: int = MAX_BEAMS) -> ScanView:
    """``scan`` thinned to ``<= max_beams`` beams, ranges in whole centimetres (0 = no return)."""
    group = max(1, math.ceil(scan.n_beams / max_beams))
    r = np.where(scan.valid(), scan.ranges_m, np.inf).astype(np.float64)
    pad = (-r.size) % group
    nearest = np.concatenate([r, np.full(pad, np.inf)]).reshape(-1, group).min(axis=1)
    cm = np.where(np.isfinite(nearest), np.clip(np.round(nearest * 100.0), 1, 1_000_000), 0)
    return ScanView(t_s=scan.t_s,
                    angle_min_rad=scan.angle_min_rad + 0.5 * (group - 1) * scan.angle_step_rad,
                    angle_step_rad=scan.angle_step_rad * group, ranges_cm=[int(c) for c in cm])


class AvoidanceViews:
    """Builds ``AvoidanceView``s, keeping the thinned sweep until a new one arrives."""

    def __init__(self, clearance_m: float) -> None:
        self.clearance_m = clearance_m
        self._scan: tuple[float, ScanView] | None = None

    def view(self, decision: AvoidanceDecision, nav: NavState, desired: Setpoint | None,
             own_xy_m: tuple[float, float] | None) -> AvoidanceView:
        """``own_xy_m``: the USV's position in the tracks' frame (None: tracks are not shown)."""
        scan = nav.scan
        sv: ScanView | None = None
        if scan is not None:
            if self._scan is None or self._scan[0] != scan.t_s:
                self._scan = (scan.t_s, scan_view(scan))
            sv = self._scan[1]
        c, s = math.cos(nav.psi_rad), math.sin(nav.psi_rad)
        tracks = []
        if own_xy_m is not None:
            for t in decision.tracks:
                dx, dy = t.x_m - own_xy_m[0], t.y_m - own_xy_m[1]
                tracks.append(TrackView(
                    track_id=t.track_id, x_m=c * dx + s * dy, y_m=-s * dx + c * dy,
                    vx_m_s=c * t.vx_m_s + s * t.vy_m_s, vy_m_s=-s * t.vx_m_s + c * t.vy_m_s,
                    radius_m=t.radius_m, moving=t.moving, is_target=t.is_target, rule=t.rule))
        chosen = decision.setpoint.psi_rad if decision.setpoint is not None else None
        way = decision.detour_xy_m[:: max(1, math.ceil(len(decision.detour_xy_m) / MAX_DETOUR_POINTS))]
        detour = [(round(c * x + s * y, 2), round(-s * x + c * y, 2)) for x, y in way]
        return AvoidanceView(
            active=decision.active, blocked=decision.blocked, rule=decision.rule,
            nearest_m=decision.nearest_m, clearance_m=self.clearance_m,
            desired_rel_rad=None if desired is None else wrap_angle(desired.psi_rad - nav.psi_rad),
            chosen_rel_rad=None if chosen is None else wrap_angle(chosen - nav.psi_rad),
            tracks=tracks, scan=sv, detour_m=detour)
