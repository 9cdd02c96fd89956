"""What the loop sends out: typed payloads for status, telemetry and video metadata.

One pydantic model per message, built by the live loop and read by the API, the page and the 3D
view. The page's TypeScript declarations (``web/js/payloads.d.ts``) are generated from these
models (``python -m usvdash.payloads > web/js/payloads.d.ts``) and a test fails when they drift,
as viser does for its messages.
"""

from __future__ import annotations

import sys
import types
import typing
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

from usvdash.types import GateMode, Verdict

TrackState = Verdict
ColregRule = Literal["head-on", "crossing-give-way", "crossing-stand-on", "overtaking", "overtaken"]
"""As ``usvdash.pipeline.avoidance.ColregRule`` (a test checks they agree)."""


class _Payload(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Pose(_Payload):
    """A boat's pose in the world frame (x east, y north, heading CCW from east)."""

    x_m: float
    y_m: float
    psi_rad: float
    u_m_s: float | None = None


class ThrustPayload(_Payload):
    """The thrust last sent, per side, in newtons."""

    left_n: float
    right_n: float


class VideoMeta(_Payload):
    """The JSON header of each binary video message (``encode.encode_video_message``)."""

    seq: int
    t_wall_s: float
    """Wall time (Unix seconds) the frame was read: glass-to-glass latency starts here."""
    t_s: float
    """Capture time on the loop's clock."""
    width: int
    height: int
    box: list[float] | None
    """The tracker's box ``[x, y, w, h]`` in this frame's pixels."""
    track_state: TrackState
    track_reason: str | None
    track_quality: TrackState
    """The supervisor's verdict (``track_state``), made worse where the box is implausible or its
    confidence low (``usvdash.pipeline.track_quality``): the page warns on it, never shows better."""
    track_quality_reason: str | None
    score: float | None
    range_m: float | None
    pixel_error_px: list[float] | None


class ScanView(_Payload):
    """A LiDAR sweep for the page, thinned to at most a few hundred beams (the nearest return of
    each group): ``ranges_cm[i]`` at ``angle_min_rad + i * angle_step_rad`` (body frame, > 0 left),
    0 = no return."""

    t_s: float
    angle_min_rad: float
    angle_step_rad: float
    ranges_cm: list[int]


class TrackView(_Payload):
    """An obstacle track in the body frame (x forward, y left), its velocity over ground rotated
    into the same axes."""

    track_id: int
    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    radius_m: float
    moving: bool
    is_target: bool
    rule: ColregRule | None


class AvoidanceView(_Payload):
    """What avoidance saw and chose this period: headings relative to the bow (> 0 left)."""

    active: bool
    blocked: bool
    rule: ColregRule | None
    nearest_m: float | None
    clearance_m: float
    desired_rel_rad: float | None
    """The heading guidance asked for, relative to the bow."""
    chosen_rel_rad: float | None
    """The heading avoidance gave the controller, relative to the bow."""
    tracks: list[TrackView]
    scan: ScanView | None
    detour_m: list[tuple[float, float]] = []
    """The planned way round an obstacle to the target, body frame (x forward, y left), at most 40
    points; empty: the straight way is open."""


class EllipseView(_Payload):
    """A one-sigma uncertainty ellipse in the world frame (the chart draws it at two sigma)."""

    along_m: float
    """Semi-axis along ``axis_rad`` (for the target: the line of sight, from the range filter)."""
    across_m: float
    """Semi-axis across it (range times the bearing filter's sigma)."""
    axis_rad: float
    """The along axis, counter-clockwise from east."""


class Telemetry(_Payload):
    """One control period, as the plots and the 3D view see it."""

    type: Literal["telemetry"] = "telemetry"
    t_s: float
    mode: GateMode
    frame_t_s: float | None
    """Capture time of the frame the setpoint came from."""
    pixel_error_x_px: float | None
    heading_error_rad: float | None
    range_m: float | None
    range_error_m: float | None
    thrust_left_n: float
    thrust_right_n: float
    usv: Pose | None
    target: Pose | None
    """The simulator's truth; None on a real boat."""
    avoidance_active: bool = False
    """The avoidance layer changed the follow setpoint to keep clear (docs/avoidance.md)."""
    avoidance_blocked: bool = False
    """No heading keeps the clearance: stopping or backing off."""
    avoidance_rule: ColregRule | None = None
    """The COLREG rule of the encounter that constrains the USV now."""
    nearest_m: float | None = None
    """Closest LiDAR return now, hull to return (m); None without a scan."""
    avoidance: AvoidanceView | None = None
    """The LiDAR view and the avoidance decision; None without a scanning sensor."""
    target_estimate_m: tuple[float, float] | None = None
    """The target's estimated position (world frame, m) from guidance's range and bearing; None
    without a range or a position."""
    target_uncertainty: EllipseView | None = None
    """How sure the target filter is of ``target_estimate_m``; None without an estimate."""
    usv_latlon_deg: tuple[float, float] | None = None
    """The boat's latitude, longitude (deg): the autopilot's GLOBAL_POSITION_INT with a MAVLink
    boat; None in the simulator (its chart is in local metres)."""


class KeepInPayload(_Payload):
    """The keep-in area the supervisor enforces (world frame, m; docs/safety.md)."""

    rings_m: list[list[tuple[float, float]]]
    """The polygon's rings (exterior first, then holes), closed; empty: no polygon."""
    max_distance_m: float | None
    """Most distance from ``start_m``; None: no limit."""
    start_m: tuple[float, float] | None
    """The start point (the first position seen); None before a position."""
    margin_m: float


class FenceCircle(_Payload):
    """A circle of the autopilot's fence."""

    lat_deg: float
    lon_deg: float
    radius_m: float
    inclusion: bool
    """True: stay inside it; False: stay out."""


class FencePayload(_Payload):
    """The autopilot's own geofence (``usvdash.mavlink.fence``): shown on the chart; the autopilot
    enforces it, not usvdash."""

    enabled: bool
    """``FENCE_ENABLE``; the chart draws a disabled fence not at all."""
    inclusions_deg: list[list[tuple[float, float]]]
    """Polygons to stay inside, ``(lat, lon)`` vertices."""
    exclusions_deg: list[list[tuple[float, float]]]
    """Polygons to stay out of."""
    circles: list[FenceCircle]
    """The fence mission's circles and ``FENCE_RADIUS`` round home."""


class ChartInfo(_Payload):
    """What the chart draws that changes rarely: the stand-off ring and the camera's view."""

    standoff_m: float
    camera_hfov_rad: float | None
    """The camera's full horizontal field of view; None before a frame."""
    crs: Literal["local", "latlon"] = "local"
    """``latlon`` with a boat whose navigation knows the globe (MAVLink); ``local`` metres otherwise."""
    datum_latlon_deg: tuple[float, float] | None = None
    """Where the local frame's origin is (the EKF origin; the simulator's ``sim.datum_latlon_deg``)."""
    tiles_url: str | None = None
    """``api.chart_tiles`` (a tile URL template) in ``latlon``; None: no base map, nothing fetched."""
    tiles_attribution: str = ""
    fence: FencePayload | None = None
    """The autopilot's fence; None without one (or before it was read)."""


class LoopPeriod(_Payload):
    """The control loop's own timing over its last ``window_s`` (wall clock), as it measured it."""

    window_s: float
    periods: int
    median_ms: float
    """Median time from one control period's start to the next."""
    worst_ms: float
    """The longest gap: how long the thrusters went at worst without a command."""
    frame_age_median_ms: float | None
    """Age of the newest frame at a period's start (the loop's clock), median; None: no frame yet."""
    frame_age_worst_ms: float | None


class RecordingStatus(_Payload):
    """What the MCAP recorder has written so far (``recording.Recorder.stats``)."""

    path: str | None
    """The file being written."""
    files: int
    messages: int
    bytes: int
    dropped: int
    """Items the loop offered that the full queue refused (never the loop waiting)."""
    error: str | None


class Status(_Payload):
    """The loop's state for ``GET /api/status`` and the status socket."""

    mode: GateMode
    armed: bool
    estop: bool
    tracker: str
    controller: str
    track_state: TrackState
    track_reason: str | None
    target_selected: bool
    lease_holder: str | None
    link_age_s: float | None
    loop_hz: float
    loop_period: LoopPeriod | None = None
    """The loop's period and frame age over its last seconds (None before two periods)."""
    camera_hz: float
    tracker_ms: float
    t_s: float
    thrust: ThrustPayload
    reason: str
    """Why the thrust is what it is (empty while driving normally)."""
    fault: str | None
    holds: int
    losses: int
    simulated: bool
    sim_speed: float
    events: list[tuple[float, str]]
    """The supervisor's and the avoidance layer's recent events, oldest first: ``(t_s, text)``."""
    recording: RecordingStatus | None = None
    """None: this run is not recorded."""
    keep_in: KeepInPayload | None = None
    """None: no keep-in area set."""
    chart: ChartInfo | None = None


# ---------------------------------------------------------------- TypeScript declarations
def _ts_type(annotation: Any) -> str:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if annotation is type(None):
        return "null"
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_ts_type(a) for a in args)
    if origin is Literal:
        return " | ".join(f'"{a}"' for a in args)
    if origin is list:
        return f"{_ts_type(args[0])}[]"
    if origin is tuple:
        return f"[{', '.join(_ts_type(a) for a in args)}]"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation.__name__
    return {bool: "boolean", int: "number", float: "number", str: "string"}[annotation]


MODELS: tuple[type[_Payload], ...] = (Pose, ThrustPayload, VideoMeta, ScanView, TrackView, AvoidanceView,
                                      EllipseView, Telemetry, KeepInPayload, FenceCircle, FencePayload,
                                      ChartInfo, LoopPeriod, RecordingStatus, Status)


def typescript() -> str:
    """The declarations of every payload, for ``web/js/payloads.d.ts``."""
    hints_ns = vars(sys.modules[__name__])
    lines = [
        "// Generated by `python -m usvdash.payloads` from usvdash/payloads.py; do not edit.",
        "// The test tests/unit/test_payloads.py fails when this file and the models differ.",
        "",
    ]
    for model in MODELS:
        hints = typing.get_type_hints(model, globalns=hints_ns)
        doc = (model.__doc__ or "").strip().splitlines()[0]
        lines.append(f"/** {doc} */")
        lines.append(f"export interface {model.__name__} {{")
        for name in model.model_fields:
            lines.append(f"  {name}: {_ts_type(hints[name])};")
        lines.extend(["}", ""])
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(typescript())
