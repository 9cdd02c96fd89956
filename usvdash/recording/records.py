"""What a recording holds: one pydantic record per usvdash topic, and the table of topics.

Times: every record carries ``t_s`` on the loop's clock (simulated seconds in the simulator,
monotonic seconds on a boat). The MCAP ``log_time`` of a message is that clock shifted onto Unix
time at the start of the recording (so Foxglove shows sensible dates and a trial faster than
real time keeps its own timeline); ``publish_time`` is the wall clock when the loop handed the
message over (``time.time_ns()``), which is what tells how much a killed process lost.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

from usvdash.payloads import Status, Telemetry
from usvdash.recording import geo, schemas
from usvdash.types import Verdict


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FrameRecord(_Record):
    """One camera frame as perception saw it: the tracker's answer, intrinsics, ground truth."""

    seq: int
    t_s: float
    t_wall_s: float
    width: int
    height: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    tracker: str
    box: list[float] | None
    """The tracker's box ``[x, y, w, h]`` in pixels (None: no target, or no box)."""
    init_box: list[float] | None = None
    """The operator's pick when the tracker was initialised on this frame."""
    score: float | None
    track_state: Verdict
    track_reason: str | None
    tracker_ms: float
    range_m: float | None
    pixel_error_px: list[float] | None
    truth_box: list[float] | None = None
    """The simulator's ground truth ``[x, y, w, h]``; None on a real boat or out of view."""
    truth_visibility: str | None = None


class NavRecord(_Record):
    """The navigation state the control loop read (``types.NavState``)."""

    t_s: float
    psi_rad: float
    r_rad_s: float
    roll_rad: float
    pitch_rad: float
    u_m_s: float
    sog_m_s: float | None
    x_m: float | None
    y_m: float | None
    range_m: float | None
    range_bearing_rad: float | None
    obstacles: list[list[float]]
    """``[range_m, bearing_rad]`` per return."""
    ages_s: dict[str, float]
    fault: str | None


class SetpointRecord(_Record):
    """What guidance asked for (heading CCW from east, surge speed) and the frame it came from."""

    t_s: float
    psi_rad: float
    u_m_s: float
    frame_t_s: float | None


class WrenchRecord(_Record):
    """The controller's output before mixing: total ``t1_n`` and differential ``t2_n`` thrust."""

    t_s: float
    controller: str
    t1_n: float
    t2_n: float


class ThrustRecord(_Record):
    """What reached the thrusters, and the supervisor's reason."""

    t_s: float
    left_n: float
    right_n: float
    mode: str
    reason: str
    saturated: bool


class EventRecord(_Record):
    """A supervisor event or an operator command."""

    t_s: float
    source: Literal["supervisor", "operator"]
    text: str
    client_id: str | None = None
    command: str | None = None
    data: dict[str, Any] | None = None


@dataclass(frozen=True)
class Topic:
    name: str
    schema_name: str
    schema: dict[str, Any]


IMAGE = Topic("/camera/image", "foxglove.CompressedImage", schemas.COMPRESSED_IMAGE)
CALIBRATION = Topic("/camera/calibration", "foxglove.CameraCalibration", schemas.CAMERA_CALIBRATION)
ANNOTATIONS = Topic("/camera/annotations", "foxglove.ImageAnnotations", schemas.IMAGE_ANNOTATIONS)
FRAME = Topic("/usvdash/frame", "usvdash.Frame", schemas.model_schema(FrameRecord))
NAV = Topic("/usvdash/nav", "usvdash.Nav", schemas.model_schema(NavRecord))
SETPOINT = Topic("/usvdash/setpoint", "usvdash.Setpoint", schemas.model_schema(SetpointRecord))
WRENCH = Topic("/usvdash/wrench", "usvdash.Wrench", schemas.model_schema(WrenchRecord))
THRUST = Topic("/usvdash/thrust", "usvdash.Thrust", schemas.model_schema(ThrustRecord))
TELEMETRY = Topic("/usvdash/telemetry", "usvdash.Telemetry", schemas.model_schema(Telemetry))
EVENTS = Topic("/usvdash/events", "usvdash.Event", schemas.model_schema(EventRecord))
STATUS = Topic("/usvdash/status", "usvdash.Status", schemas.model_schema(Status))
TF = Topic("/tf", "foxglove.FrameTransforms", schemas.FRAME_TRANSFORMS)
SCENE = Topic("/scene", "foxglove.SceneUpdate", schemas.SCENE_UPDATE)
SCAN = Topic("/lidar/scan", "foxglove.LaserScan", schemas.LASER_SCAN)
MAP_USV = Topic("/map/usv", "foxglove.LocationFix", geo.LOCATION_FIX)
MAP_TARGET = Topic("/map/target", "foxglove.LocationFix", geo.LOCATION_FIX)
MAP_AREAS = Topic("/map/areas", "foxglove.GeoJSON", geo.GEOJSON)

TOPICS: tuple[Topic, ...] = (IMAGE, CALIBRATION, ANNOTATIONS, FRAME, NAV, SETPOINT, WRENCH, THRUST, TELEMETRY,
                             EVENTS, STATUS, TF, SCENE, SCAN, MAP_USV, MAP_TARGET, MAP_AREAS)
