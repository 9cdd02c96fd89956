"""Typed settings: one nested pydantic model, loaded from an optional YAML file plus
``USVDASH_*`` environment overrides (nested with ``__``, e.g. ``USVDASH_API__PORT=8001``).

Nothing here runs at import time: ``load_settings(path)`` returns a value the app factory,
the trial runner and the benchmark take. Every model forbids unknown keys, so a misspelt
setting is an error that names it instead of a silent new option.
"""

from __future__ import annotations

import math
import os
from contextvars import ContextVar
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, PydanticBaseSettingsSource, SettingsConfigDict

from usvdash.errors import ConfigError


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


# ---------------------------------------------------------------- the boat
class ThrusterSettings(_Section):
    """Per-side thrust limits (they bound every command that reaches the thrusters) and response."""

    min_n: float = Field(-25.0, le=0, description="most reverse thrust per side")
    max_n: float = Field(50.0, gt=0, description="most forward thrust per side")
    lag_s: float = Field(0.15, ge=0, description="first-order lag time constant")
    deadband_n: float = Field(0.5, ge=0, description="commands smaller than this give no thrust")
    asymmetry: float = Field(
        0.0, ge=-0.5, le=0.5, description="thrust mismatch a: the right side gives (1 + a) times"
        " its command, the left (1 - a) times (a true property of a simulated boat; the"
        " controllers do not use it, their integral action absorbs it)",
    )


class VehicleSettings(_Section):
    """The boat: the reference catamaran (paper) plus Fossen/Otter-style added mass, drag and
    windage, and its thrusters. Controllers derive their model from it; the simulator simulates
    it unless ``sim.vehicle`` gives the simulated boat other (true) parameters.
    """

    length_m: float = Field(1.5, gt=0)
    beam_m: float = Field(0.8, gt=0)
    mass_kg: float = Field(20.0, gt=0)
    izz_kg_m2: float = Field(3.2, gt=0)
    thruster_arm_m: float = Field(0.4, gt=0, description="half the distance between the thrusters")
    added_mass_surge_kg: float = Field(22.0, ge=0)
    added_mass_sway_kg: float = Field(30.0, ge=0)
    added_mass_yaw_kg_m2: float = Field(8.64, ge=0)
    surge_drag_lin_n_s_m: float = Field(16.7, ge=0)
    surge_drag_quad_n_s2_m2: float = Field(5.6, ge=0)
    sway_drag_lin_n_s_m: float = Field(40.0, ge=0)
    sway_drag_quad_n_s2_m2: float = Field(30.0, ge=0)
    yaw_drag_lin_n_m_s: float = Field(8.6, ge=0)
    yaw_drag_quad_n_m_s2: float = Field(86.0, ge=0)
    yaw_sway_coupling_kg: float = Field(
        0.0, ge=0, description="destabilising sway-yaw coupling c (a Munk-type moment"
        " N = -c u v, N m); the hull is straight-line unstable above"
        " u = sqrt(d_v d_r / (m c)) (docs/control.md)",
    )
    cruise_speed_m_s: float = Field(1.5, gt=0)
    windage_front_m2: float = Field(0.3, ge=0, description="frontal area above water")
    windage_side_m2: float = Field(0.6, ge=0, description="lateral area above water")
    wind_cx: float = Field(0.6, ge=0, description="surge wind-force coefficient")
    wind_cy: float = Field(0.55, ge=0, description="sway wind-force coefficient")
    wind_cn: float = Field(0.05, ge=0, description="yaw wind-moment coefficient (per length)")
    thrusters: ThrusterSettings = ThrusterSettings()


SeaStateName = Literal["calm", "moderate", "rough"]
VisibilityName = Literal["clear", "haze", "fog", "dust"]


class SeaSettings(_Section):
    """Pierson-Moskowitz waves; ``state`` picks gain and period unless they are given."""

    state: SeaStateName = "moderate"
    gain: float | None = Field(None, ge=0, le=5, description="None: the state's gain")
    period_s: float | None = Field(None, gt=0.5, le=30, description="None: the state's period")
    wave_direction_rad: float = 0.0
    severity: float = Field(1.0, ge=0, le=10, description="scales roll/pitch response for stress tests")
    roll_period_s: float = Field(1.0, gt=0, description="natural period of the roll/pitch filter")
    roll_damping: float = Field(0.2, gt=0, description="damping ratio of the roll/pitch filter")
    current_m_s: tuple[float, float] = (0.0, 0.0)


class WindSettings(_Section):
    mean_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_m_s: float = Field(0.0, ge=0)
    gust_tau_s: float = Field(2.0, gt=0)
    air_density_kg_m3: float = Field(1.224, gt=0)


class VisibilitySettings(_Section):
    """Haze/fog/dust (I = J t + A (1 - t), t = exp(-beta d)) and the sun that makes glint."""

    kind: VisibilityName = "clear"
    visibility_m: float | None = Field(None, ge=1, le=100_000, description="None: the kind's default")
    sun_azimuth_rad: float = Field(0.5, description="world azimuth of the sun (CCW from east)")
    sun_elevation_deg: float = Field(25.0, gt=0, lt=90)
    glint_gain: float = Field(0.5, ge=0, le=3, description="strength of sun glint on the sea")


class CameraSettings(_Section):
    width_px: int = Field(640, ge=64, le=1920)
    height_px: int = Field(480, ge=48, le=1080)
    fps: float = Field(30.0, gt=0, le=120)
    hfov_deg: float = Field(60.0, gt=1, lt=179)
    mount_height_m: float = Field(0.6, gt=0)
    noise_sigma: float = Field(0.007, ge=0, le=0.2, description="pixel noise, fraction of 255")
    droplets: int = Field(0, ge=0, le=50, description="water droplets on the lens")
    splash_rate_hz: float = Field(0.0, ge=0, le=5, description="mean rate of splash-blur events")


class LidarSettings(_Section):
    range_max_m: float = Field(30.0, gt=0)
    range_min_m: float = Field(0.04, ge=0)
    fov_deg: float = Field(270.0, gt=0, le=360)
    noise_m: float = Field(0.01, ge=0)
    bearing_noise_rad: float = Field(0.003, ge=0)
    dropout_prob: float = Field(0.02, ge=0, le=1)
    rate_hz: float = Field(30.0, gt=0)
    beams: int = Field(720, ge=8, le=4096, description="beams of the planar scan over fov_deg")
    scan_dropout_prob: float = Field(
        0.02, ge=0, le=1, description="chance a beam that hits something returns nothing (spray, wet surfaces)"
    )
    spray_clutter_per_sweep: float = Field(
        4.0, ge=0, le=100, description="mean spurious short returns per sweep at spray level 1 (a storm)"
    )
    spray_range_m: float = Field(1.5, gt=0, le=10, description="spray returns lie between range_min_m and this")

    @model_validator(mode="after")
    def _check_ranges(self) -> LidarSettings:
        if not self.range_min_m < self.range_max_m:
            raise ValueError(f"range_min_m must be < range_max_m ({self.range_max_m}), got {self.range_min_m}")
        return self


class ImuSettings(_Section):
    attitude_noise_rad: float = Field(0.002, ge=0)
    yaw_noise_rad: float = Field(0.005, ge=0)
    yaw_rate_noise_rad_s: float = Field(0.002, ge=0)
    yaw_rate_bias_rad_s: float = Field(0.0005)


class DvlSettings(_Section):
    noise_m_s: float = Field(0.01, ge=0)


ScenarioName = Literal[
    "line", "triangle", "circle", "waypoints", "evasive",
    "gap", "slalom", "pier",
    "crossing-starboard", "crossing-port", "head-on", "overtaking", "overtaken",
    "keep-in",
]
ColregRule = Literal["head-on", "crossing-give-way", "crossing-stand-on", "overtaking", "overtaken"]
"""The USV's role in an encounter (COLREG rules 13-17)."""

OBSTACLE_SCENARIOS: tuple[str, ...] = ("gap", "slalom", "pier")
"""Scenarios whose target passes static obstacles the USV must go around (``usvdash.sim.scenes``)."""
SAFETY_SCENARIOS: tuple[str, ...] = ("keep-in",)
"""Scenarios that test a supervisor rule: ``keep-in`` (the target runs out of the keep-in area and back)."""
ENCOUNTER_RULES: dict[str, ColregRule] = {
    "crossing-starboard": "crossing-give-way",
    "crossing-port": "crossing-stand-on",
    "head-on": "head-on",
    "overtaking": "overtaking",
    "overtaken": "overtaken",
}
"""Encounter scenarios (one other vessel) and the USV's expected COLREG role in each."""
ENCOUNTER_SCENARIOS: tuple[str, ...] = tuple(ENCOUNTER_RULES)


def expected_rule(scenario: str) -> ColregRule | None:
    """The USV's COLREG role in an encounter scenario; None for any other scenario."""
    return ENCOUNTER_RULES.get(scenario)


KEEP_IN_EDGE_AHEAD_M = 25.0
"""How far east of the target's start the ``keep-in`` scenario's keep-in area ends."""


def scenario_keep_in_area(t: TargetSettings) -> dict[str, Any] | None:
    """The keep-in area (a GeoJSON Polygon, local metres) a scenario brings; None for all but ``keep-in``."""
    if t.scenario != "keep-in":
        return None
    x_edge = t.start_distance_m + KEEP_IN_EDGE_AHEAD_M
    ring = [[-20.0, -30.0], [x_edge, -30.0], [x_edge, 30.0], [-20.0, 30.0], [-20.0, -30.0]]
    return {"type": "Polygon", "coordinates": [ring]}


KEEP_IN_SCENARIO_MARGIN_M = 6.0
"""The ``keep-in`` scenario's margin: the USV stops far enough inside to keep the target coming back in view."""


def with_scenario_keep_in(settings: Settings, target: TargetSettings) -> Settings:
    """``settings`` with the keep-in area ``target``'s scenario brings, where they set none of their own."""
    area = scenario_keep_in_area(target)
    if area is None or settings.safety.keep_in.area is not None:
        return settings
    keep_in = settings.safety.keep_in.model_copy(update={"area": area, "margin_m": KEEP_IN_SCENARIO_MARGIN_M})
    return settings.model_copy(update={"safety": settings.safety.model_copy(update={"keep_in": keep_in})})


class TargetSettings(_Section):
    """The target boat: its path (``scenario``), simple dynamics, shape and colours."""

    scenario: ScenarioName = "triangle"
    speed_m_s: float = Field(0.8, ge=0)
    start_distance_m: float = Field(15.0, gt=0)
    length_m: float = Field(2.0, gt=0)
    beam_m: float = Field(0.9, gt=0)
    freeboard_m: float = Field(0.35, gt=0, description="hull height above the waterline")
    cabin_height_m: float = Field(0.45, ge=0)
    hull_bgr: tuple[int, int, int] = (235, 235, 235)
    cabin_bgr: tuple[int, int, int] = (60, 60, 180)
    waypoints_m: list[tuple[float, float]] = Field(
        default_factory=list, description="world x, y of the 'waypoints' scenario (looped)"
    )
    triangle_side_m: float = Field(20.0, gt=0)
    circle_radius_m: float = Field(10.0, gt=0)
    turn_rate_max_rad_s: float = Field(0.5, gt=0)
    speed_tau_s: float = Field(1.5, gt=0, description="first-order lag of the target's speed")
    evasive_leg_s: float = Field(4.0, gt=0, description="mean time between evasive manoeuvres")
    distractors: int = Field(0, ge=0, le=10)


# ---------------------------------------------------------------- obstacles and other vessels
class BuoyObstacle(_Section):
    """A buoy: a circle on the water (the scan) and a small cylinder (the camera)."""

    kind: Literal["buoy"] = "buoy"
    x_m: float = Field(allow_inf_nan=False)
    y_m: float = Field(allow_inf_nan=False)
    radius_m: float = Field(0.4, gt=0, le=10)


class MooredObstacle(_Section):
    """A moored (still) boat: its hull rectangle; drawn with the boat mesh."""

    kind: Literal["moored"] = "moored"
    x_m: float = Field(allow_inf_nan=False)
    y_m: float = Field(allow_inf_nan=False)
    psi_rad: float = Field(0.0, allow_inf_nan=False, description="bow direction, CCW from east")
    length_m: float = Field(4.0, gt=0, le=100)
    beam_m: float = Field(1.6, gt=0, le=30)


class PolylineObstacle(_Section):
    """A pier, jetty or shoreline: each segment a box ``width_m`` wide (0: a thin wall)."""

    kind: Literal["polyline"] = "polyline"
    points_m: list[tuple[float, float]] = Field(min_length=2, description="world x, y of the vertices (m)")
    width_m: float = Field(1.0, ge=0, le=50)
    height_m: float = Field(1.0, gt=0, le=20, description="above the water, for the camera")

    @model_validator(mode="after")
    def _check_points(self) -> PolylineObstacle:
        for i, (x, y) in enumerate(self.points_m):
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"points_m[{i}] must be finite, got {(x, y)!r}")
        for i, (a, b) in enumerate(zip(self.points_m, self.points_m[1:], strict=False)):
            if math.hypot(b[0] - a[0], b[1] - a[1]) <= 1e-6:
                raise ValueError(f"points_m[{i}] and points_m[{i + 1}] coincide at {a!r}")
        return self


ObstacleSettings = Annotated[BuoyObstacle | MooredObstacle | PolylineObstacle, Field(discriminator="kind")]
"""One static obstacle, told apart by ``kind``: ``buoy``, ``moored`` or ``polyline``."""


class VesselSettings(_Section):
    """Another vessel under way on a straight course (encounters); it does not give way."""

    x_m: float = Field(allow_inf_nan=False)
    y_m: float = Field(allow_inf_nan=False)
    psi_rad: float = Field(allow_inf_nan=False, description="course, CCW from east")
    speed_m_s: float = Field(1.0, ge=0, le=20)
    length_m: float = Field(4.0, gt=0, le=100)
    beam_m: float = Field(1.6, gt=0, le=30)


DEFAULT_DATUM_LATLON_DEG = (52.1, 4.1)
"""Open water in the North Sea, 12 km off the Dutch coast: a base map there shows sea."""


class SimSettings(_Section):
    seed: int = 0
    dt_s: float = Field(0.01, gt=0, le=0.01, description="RK4 step")
    vehicle: VehicleSettings | None = Field(
        None, description="the simulated boat's true parameters; None: the top-level vehicle"
    )
    sea: SeaSettings = SeaSettings()
    wind: WindSettings = WindSettings()
    visibility: VisibilitySettings = VisibilitySettings()
    camera: CameraSettings = CameraSettings()
    lidar: LidarSettings = LidarSettings()
    imu: ImuSettings = ImuSettings()
    dvl: DvlSettings = DvlSettings()
    target: TargetSettings = TargetSettings()
    obstacles: list[ObstacleSettings] = Field(
        default_factory=list, description="static obstacles, added to those of the scenario"
    )
    vessels: list[VesselSettings] = Field(
        default_factory=list, description="vessels on straight courses, added to those of the scenario"
    )
    datum_latlon_deg: tuple[float, float] = Field(
        DEFAULT_DATUM_LATLON_DEG, description="latitude, longitude (deg) of the local frame's origin:"
        " the recording's LocationFix and GeoJSON topics place the simulator's metres around it"
    )

    @field_validator("datum_latlon_deg")
    @classmethod
    def _check_datum(cls, v: tuple[float, float]) -> tuple[float, float]:
        lat, lon = v
        if not (math.isfinite(lat) and math.isfinite(lon) and -85.0 <= lat <= 85.0 and -180.0 <= lon <= 180.0):
            raise ValueError(f"must be (latitude in [-85, 85], longitude in [-180, 180]) deg, got {v}")
        return v


# ---------------------------------------------------------------- perception + guidance
class GuidanceSettings(_Section):
    """Box -> heading and speed setpoint (docs/control.md). Laws: ``standoff`` (default), ``paper``."""

    speed_law: Literal["standoff", "paper"] = "standoff"
    standoff_m: float = Field(8.0, gt=0, description="d_desired: distance to hold behind the target")
    range_max_m: float = Field(30.0, gt=0, description="R_max: beyond it, full speed")
    u_max_m_s: float = Field(2.0, gt=0)
    u_min_m_s: float = Field(
        -0.5, ge=-1.0, le=0.0, description="standoff law: most reverse speed asked for (backs off)"
    )
    k_range_1_s: float = Field(0.3, ge=0, description="standoff law gain on range error")
    coast_s: float = Field(2.0, ge=0, description="keep the predicted target this long after loss")
    search_s: float = Field(10.0, ge=0, description="then turn toward the last bearing this long")
    search_speed_m_s: float = Field(0.3, ge=0)
    search_turn_rad: float = Field(0.5, ge=0, description="search heading: last bearing + this, toward its side")
    lidar_gate_rad: float = Field(
        0.2, gt=0, description="a LiDAR return this close to the camera bearing is the target"
    )
    bearing_sigma_rad: float = Field(0.01, gt=0, description="target filter: bearing measurement noise")
    bearing_accel_rad_s2: float = Field(0.2, gt=0, description="target filter: bearing process noise")
    range_sigma_m: float = Field(0.05, gt=0, description="target filter: range measurement noise")
    range_accel_m_s2: float = Field(0.5, gt=0, description="target filter: range process noise")


class AvoidanceSettings(_Section):
    """LiDAR obstacle avoidance between guidance and the controller (docs/avoidance.md)."""

    enabled: bool = Field(True, description="blend the follow setpoint with avoidance when a scan exists")
    clearance_m: float = Field(
        2.0, ge=0.5, le=20.0, description="m; hull-to-return distance never traded away (target included)"
    )
    own_radius_m: float = Field(
        0.85, gt=0, le=5.0, description="m; the USV as a circle about the LiDAR (its hull's half-diagonal)"
    )
    horizon_s: float = Field(6.0, gt=0, le=60.0, description="s; how far ahead static returns and vessels are checked")
    target_horizon_s: float = Field(
        1.5, gt=0, le=10.0, description="s; the followed boat's (short) horizon: following is never flagged"
    )
    reaction_s: float = Field(
        0.5, ge=0, le=5.0, description="s; the current velocity is kept this long before a candidate's"
    )
    turn_rate_rad_s: float = Field(
        0.8, gt=0, le=10.0, description="rad/s; the present velocity lasts |heading change| / this longer"
    )
    accel_m_s2: float | None = Field(
        0.8, gt=0, le=20.0,
        description="m/s^2; when blocked, escapes are judged with the speed changing this fast (None: at once)",
    )
    margin_m: float = Field(1.5, ge=0.01, le=20.0, description="m; beyond the clearance, closer costs more")
    w_margin: float = Field(1.0, ge=0, le=100.0, description="cost weight: clearance inside the margin")
    u_max_m_s: float = Field(2.0, gt=0, le=10.0, description="m/s; the fastest candidate speed")
    u_reverse_m_s: float = Field(-1.2, ge=-2.0, le=0.0, description="m/s; the fastest backing-off candidate")
    n_headings: int = Field(36, ge=8, le=360, description="candidate headings around the circle")
    n_speeds: int = Field(5, ge=2, le=20, description="candidate speeds from 0 to u_max_m_s")
    fov_rad: float = Field(0.52, gt=0, le=3.2, description="rad; half the camera's view: the target kept inside")
    w_velocity: float = Field(1.0, ge=0, le=100.0, description="cost weight: velocity off the follow setpoint's")
    w_heading: float = Field(0.2, ge=0, le=100.0, description="cost weight: heading off the follow setpoint")
    w_fov: float = Field(4.0, ge=0, le=100.0, description="cost weight: target outside the camera's view")
    w_wait: float = Field(1.0, ge=0, le=100.0, description="cost weight: standing still while guidance asks to go")
    wait_s: float = Field(4.0, gt=0, le=120.0, description="s; standing still costs w_wait in full after this")
    w_hysteresis: float = Field(0.3, ge=0, le=100.0, description="cost weight: heading off the last choice")
    detour: bool = Field(
        True, description="plan a way round static obstacles that stand between us and the target",
    )
    detour_speed_m_s: float = Field(
        1.0, ge=0, le=10.0,
        description="m/s; at least this fast on a way round an obstacle (the target nearer than the way is long)",
    )
    segment_gap_m: float = Field(0.5, gt=0, le=10.0, description="m; breakpoint: base gap between adjacent returns")
    segment_gap_ratio: float = Field(
        0.05, ge=0, le=1.0, description="breakpoint growth with range (adaptive threshold: gap + ratio * r)"
    )
    segment_max_skip: int = Field(3, ge=0, le=20, description="beams without a return that do not split a cluster")
    clutter_min_points: int = Field(
        5, ge=1, le=50, description="fewer returns than this (where an object would give more) is spray"
    )
    target_gate_rad: float = Field(
        0.2, gt=0, le=1.0, description="rad; a cluster this close in bearing may be the target"
    )
    target_gate_m: float = Field(2.5, gt=0, le=20.0, description="m; and this close in range (when guidance has one)")
    track_gate_chi2: float = Field(9.21, gt=0, le=100.0, description="Mahalanobis^2 gate of track association (2 dof)")
    track_birth_hits: int = Field(3, ge=1, le=20, description="M of M-of-N: hits to confirm a track")
    track_birth_window: int = Field(5, ge=1, le=40, description="N of M-of-N")
    track_max_misses: int = Field(10, ge=1, le=200, description="scans without a hit before a track dies")
    moving_speed_m_s: float = Field(0.15, ge=0, le=5.0, description="m/s; a track faster than this is a vessel")
    vessel_max_radius_m: float = Field(4.0, gt=0, le=50.0, description="m; a larger cluster is never a vessel")
    colreg_cpa_m: float = Field(10.0, gt=0, le=500.0, description="m; an encounter needs a CPA below this")
    colreg_horizon_s: float = Field(30.0, gt=0, le=600.0, description="s; and 0 < TCPA below this")


class PipelineSettings(_Section):
    source: str = Field("sim", description="frame source: sim, video, images, camera")
    source_params: dict[str, Any] = Field(default_factory=dict)
    calibration: str | None = Field(
        None, description="camera calibration file (YAML/JSON: camera_matrix, dist_coeffs,"
        " image_size) for a non-simulated source"
    )
    nav: str = Field("sim", description="navigation source: sim, scripted, replay, mavlink")
    nav_params: dict[str, Any] = Field(default_factory=dict)
    tracker: str = "nanotrack"
    tracker_params: dict[str, Any] = Field(default_factory=dict)
    guidance: GuidanceSettings = GuidanceSettings()
    avoidance: AvoidanceSettings = AvoidanceSettings()


# ---------------------------------------------------------------- control
class ControlSettings(_Section):
    controller: str = "lqr"
    rate_hz: float = Field(50.0, gt=0, le=1000)
    gains: dict[str, dict[str, float]] = Field(
        default_factory=dict, description="per controller name, gain overrides"
    )
    actuator: str = "sim"
    actuator_params: dict[str, Any] = Field(default_factory=dict)
    bench_test_links: bool = Field(
        False, description="allow a hardware actuator with simulated navigation (a bench test of"
        " the links with the boat out of the water); refused otherwise"
    )
    loop_niceness: int = Field(
        -10, ge=-20, le=19, description="the loop process's scheduling priority (nice) in `usvdash"
        " serve`: below the web server's 0, so a busy machine runs the control period first; a raise"
        " needs CAP_SYS_NICE (root, or systemd's Nice=), else the loop runs at the inherited priority"
        " and says so"
    )


# ---------------------------------------------------------------- video for a ground station
class VideoSettings(_Section):
    """H.264 of the tracker's frames over RTP/UDP (QGroundControl's video; docs/hardware.md, "Video")."""

    rtp: str = Field(
        "auto", description="where the RTP/UDP stream goes: auto (127.0.0.1:5600 when api.gcs_connection"
        " is set, else off), off, or HOST:PORT (QGroundControl listens on UDP 5600)",
    )
    bitrate_bps: int = Field(2_000_000, ge=100_000, le=50_000_000, description="bit/s; the encoder's average and cap")
    gop_frames: int = Field(15, ge=1, le=600, description="frames from one IDR to the next (a late joiner waits this)")
    framerate_hz: float = Field(30.0, gt=0, le=240, allow_inf_nan=False, description="Hz; nominal, for rate control")
    encoder: str = Field("auto", description="auto (hardware when present, else libx264) or an FFmpeg encoder name")

    @model_validator(mode="after")
    def _check_rtp(self) -> VideoSettings:
        self.rtp_target()  # ValueError names the field
        return self

    def rtp_target(self, gcs_connection: str | None = None) -> tuple[str, int] | None:
        """``(host, port)`` the stream goes to, or None when off; "auto" follows ``gcs_connection``."""
        value = self.rtp.strip()
        if value == "off" or (value == "auto" and not gcs_connection):
            return None
        if value == "auto":
            return ("127.0.0.1", 5600)
        host, sep, port = value.rpartition(":")
        host = host.strip("[]")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"api.video.rtp must be auto, off or HOST:PORT (port 1-65535), got {self.rtp!r}")
        return (host, int(port))


# ---------------------------------------------------------------- WebRTC video for the page
class IceServer(_Section):
    """One STUN or TURN server, as the browser's ``RTCIceServer`` takes it (docs/hardware.md)."""

    urls: list[str] = Field(min_length=1, description="stun:HOST:PORT, turn:HOST:PORT?transport=udp|tcp or turns:")
    username: str | None = None
    credential: str | None = None

    @field_validator("urls")
    @classmethod
    def _check_urls(cls, v: list[str]) -> list[str]:
        for url in v:
            if not url.startswith(("stun:", "turn:", "turns:")):
                raise ValueError(f"api.webrtc.ice_servers urls must start with stun:, turn: or turns:, got {url!r}")
        return v


class WebRtcSettings(_Section):
    """H.264 over WebRTC to the operator's page, one encoder per viewer (docs/dashboard.md, "Video")."""

    enabled: bool = Field(True, description="offer WebRTC to the page (it falls back to /ws/video without)")
    ice_servers: list[IceServer] = Field(
        default_factory=list, description="STUN/TURN servers for both ends; viewers behind NAT need them"
    )
    host_addresses: list[str] = Field(
        default_factory=list, description="the server's host ICE candidates; empty: every interface address"
        " but loopback. 127.0.0.1 serves a browser on the same machine that has no other interface",
    )
    bitrate_bps: int = Field(800_000, ge=100_000, le=20_000_000, description="bit/s of a new viewer's encoder")
    max_bitrate_bps: int = Field(4_000_000, ge=100_000, le=20_000_000, description="the highest cap a viewer may pick")
    max_peers: int = Field(16, ge=1, le=256, description="WebRTC viewers at once (409 above)")

    @field_validator("host_addresses")
    @classmethod
    def _check_addresses(cls, v: list[str]) -> list[str]:
        import ipaddress

        for address in v:
            try:
                ipaddress.ip_address(address)
            except ValueError:
                raise ValueError(f"api.webrtc.host_addresses must be IP addresses, got {address!r}") from None
        return v

    @model_validator(mode="after")
    def _check_bitrate(self) -> WebRtcSettings:
        if self.bitrate_bps > self.max_bitrate_bps:
            raise ValueError(f"api.webrtc.bitrate_bps ({self.bitrate_bps}) must be <= max_bitrate_bps"
                             f" ({self.max_bitrate_bps})")
        return self


# ---------------------------------------------------------------- operator link
class RateSettings(_Section):
    """One token bucket: ``per_s`` requests a second sustained, ``burst`` at once."""

    per_s: float = Field(gt=0, allow_inf_nan=False, description="requests a second, sustained")
    burst: float = Field(ge=1, allow_inf_nan=False, description="requests at once, after a quiet spell")


def _rate(per_s: float, burst: float) -> RateSettings:
    return RateSettings(per_s=per_s, burst=burst)


class LimitSettings(_Section):
    """Rate limits and socket caps, per client and for all clients together (docs/api.md,
    "Limits"); the defaults are far above what an operator's page sends."""

    open_route: RateSettings = Field(
        _rate(20.0, 100.0), description="per client address: /api/health, /openapi.json, the page and"
        " its files (routes that need no credential)")
    open_route_total: RateSettings = Field(_rate(200.0, 400.0), description="the same, all clients together")
    login: RateSettings = Field(_rate(10.0, 30.0), description="per client address: /api/login")
    login_total: RateSettings = Field(_rate(50.0, 100.0), description="/api/login, all clients together")
    handshake: RateSettings = Field(_rate(10.0, 30.0), description="per client: WebSocket handshakes")
    handshake_total: RateSettings = Field(_rate(100.0, 200.0), description="handshakes, all clients together")
    socket_message: RateSettings = Field(
        _rate(200.0, 400.0), description="per client and per kind (heartbeat, manual, ack, other):"
        " messages on its sockets; the e-stop is never limited")
    socket_message_total: RateSettings = Field(_rate(1000.0, 2000.0), description="per kind, all clients together")
    max_sockets_per_client: int = Field(16, ge=1, description="open WebSockets of one session or token")
    max_sockets_total: int = Field(256, ge=1, description="open WebSockets of the whole server")
    new_devices_per_address: int = Field(
        5, ge=0, description="new device ids (the wrong-token throttle's key of a known browser) one"
        " client address may get per new_devices_window_s; none is ever evicted for a new one")
    new_devices_window_s: float = Field(3600.0, gt=0, allow_inf_nan=False)

    def rates(self, kind: str) -> tuple[RateSettings, RateSettings]:
        """The (per client, all clients) buckets of ``kind``; socket message kinds share one pair."""
        if kind in ("open_route", "login", "handshake"):
            return getattr(self, kind), getattr(self, f"{kind}_total")
        return self.socket_message, self.socket_message_total


class ApiSettings(_Section):
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    operator_tokens: list[str] = Field(default_factory=list)
    viewer_tokens: list[str] = Field(default_factory=list)
    allowed_origins: list[str] = Field(
        default_factory=list,
        description="extra page origins (scheme://host:port) allowed on sockets and state-changing routes",
    )
    allowed_hosts: list[str] = Field(
        default_factory=list,
        description="Host header names accepted besides the bound host, localhost, 127.0.0.1 and ::1",
    )
    trusted_proxies: list[str] = Field(
        default_factory=list,
        description="addresses whose X-Forwarded-For/-Proto are believed; empty = no proxy headers trusted",
    )
    max_body_bytes: int = Field(16384, gt=0, le=2**24, description="largest request body (413 above)")
    session_idle_s: float = Field(1800.0, gt=0, description="a session unused this long ends")
    session_max_s: float = Field(43200.0, gt=0, description="a session ends this long after log-in")
    max_sessions: int = Field(1000, gt=0, description="oldest sessions are dropped above this")
    auth_max_failures: int = Field(10, gt=0, description="wrong tokens per client per auth_window_s")
    auth_window_s: float = Field(60.0, gt=0)
    max_message_bytes: int = Field(4096, gt=0)
    max_messages_per_s: float = Field(100.0, gt=0)
    jpeg_quality: int = Field(80, ge=10, le=100)
    viser_port: int = Field(0, ge=0, le=65535, description="127.0.0.1 only; 0 = any free port")
    enable_viser: bool = True
    gcs_connection: str | None = Field(
        None, description="speak MAVLink as a camera to a ground station here (pymavlink"
        " connection, e.g. udpout:127.0.0.1:14550): QGroundControl's video tracking picks targets"
    )
    gcs_status_hz: float = Field(10.0, ge=10.0, le=50.0, description="CAMERA_TRACKING_IMAGE_STATUS rate")
    gcs_system_id: int = Field(1, ge=1, le=255, description="the boat's MAVLink system id")
    video: VideoSettings = VideoSettings()
    limits: LimitSettings = LimitSettings()
    webrtc: WebRtcSettings = WebRtcSettings()
    chart_tiles: str | None = Field(
        None, description="the chart's base map with a MAVLink boat: a tile URL template"
        " (https://host/{z}/{x}/{y}.png, OSM or OpenSeaMap style); None: no tiles, nothing fetched"
    )
    chart_tiles_attribution: str = Field("", max_length=200, description="shown under the tiles")

    @field_validator("chart_tiles")
    @classmethod
    def _check_tiles(cls, v: str | None) -> str | None:
        if v is not None:
            from usvdash.tiles import tile_origin

            tile_origin(v)  # ValueError says what is wrong with the template
        return v


# ---------------------------------------------------------------- recording (MCAP)
class RecordingSettings(_Section):
    """Every ``serve`` run is kept as MCAP files (docs/recording.md): rotated, with a retention limit."""

    enabled: bool = Field(True, description="record serve runs; --no-record switches it off")
    folder: str = Field("recordings", description="where the files go (relative: to the working directory)")
    max_file_bytes: int = Field(
        1 << 30, ge=1 << 20, description="bytes; a file this big is closed and a new one started"
    )
    max_file_s: float = Field(
        600.0, gt=0, allow_inf_nan=False, description="s (wall clock); a file this old is rotated"
    )
    max_total_bytes: int = Field(
        2 << 30, ge=1 << 20,
        description="bytes; the oldest recordings are deleted beyond this (a serve run writes about"
                    " 18-20 MB a minute, so 2 GiB keeps the last 1.5-2 hours)",
    )
    max_files: int = Field(200, ge=1, description="files kept in the folder at most (oldest go first)")
    flush_interval_s: float = Field(
        0.5, gt=0, le=1.0, allow_inf_nan=False,
        description="s; a chunk is closed and flushed at least this often (SIGKILL loses at most this)",
    )
    queue_size: int = Field(
        2048, ge=16, description="messages waiting for the writer; more are dropped and counted"
    )
    status_interval_s: float = Field(1.0, gt=0, allow_inf_nan=False, description="s; how often the status is kept")
    foxglove: bool = Field(False, description="serve the recorded topics live to Foxglove (WebSocket, 127.0.0.1)")
    foxglove_port: int = Field(8765, ge=0, le=65535, description="the Foxglove server's port (0: any free one)")
    images: bool = Field(
        True, description="record the camera frames; False keeps boxes, navigation, setpoints, thrust,"
        " commands and events only (trials, unless `trial --record`)",
    )
    track_recorded_frames: bool = Field(
        True, description="while recording, the tracker works on the recorded JPEG (decoded), so a"
        " replay gives it the same pixels and reproduces its boxes; costs one JPEG decode per frame",
    )


# ---------------------------------------------------------------- safety (the supervisor)
class KeepInSettings(_Section):
    """The keep-in area autonomy may not leave (docs/safety.md, "Keep-in area"); none by default."""

    area: dict[str, Any] | None = Field(
        None, description="GeoJSON Polygon (or Feature of one) in the local frame: [x_m east, y_m north]"
                          " positions, closed rings, holes allowed; None: no polygon",
    )
    max_distance_m: float | None = Field(
        None, gt=0, allow_inf_nan=False, description="m; most distance from the start point; None: no limit",
    )
    margin_m: float = Field(
        1.0, ge=0, allow_inf_nan=False,
        description="m; kept beyond the coasting distance between the boat under way and the edge",
    )

    @model_validator(mode="after")
    def _check_area(self) -> KeepInSettings:
        if self.area is not None:
            from usvdash.control.supervisor.keep_in import parse_polygon

            parse_polygon(self.area, "safety.keep_in.area")  # ValueError names the field
        return self


class SafetySettings(_Section):
    """Timeouts and track rules of the supervisor (docs/safety.md, "Supervisor rules")."""

    heartbeat_timeout_s: float = Field(
        0.5, gt=0, allow_inf_nan=False,
        description="s; no heartbeat from the lease holder this long -> zero thrust",
    )
    disarm_timeout_s: float = Field(
        5.0, gt=0, allow_inf_nan=False,
        description="s; no heartbeat this long -> disarm and release the lease",
    )
    manual_timeout_s: float = Field(
        0.5, gt=0, allow_inf_nan=False, description="s; life of one manual command (deadman)"
    )
    coast_s: float = Field(
        2.0, ge=0, allow_inf_nan=False,
        description="s; after a loss, coast on the target filter this long, then hold",
    )
    range_follow_s: float = Field(
        15.0, ge=0, allow_inf_nan=False,
        description="s; after a loss, follow the range sensor's track of the same boat at most this"
                    " long (0: never), then hold",
    )
    detour_coast_s: float = Field(
        10.0, ge=0, allow_inf_nan=False,
        description="s; after a loss, coast on the target filter at most this long while the avoidance"
                    " layer's way round an obstacle turns the camera off the target (0: never), then hold",
    )
    max_frame_age_s: float = Field(
        0.5, gt=0, allow_inf_nan=False,
        description="s; a setpoint from an older frame (from capture) gives zero thrust",
    )
    stall_disarm_s: float = Field(
        3.0, gt=0, allow_inf_nan=False,
        description="s; stale frames this long while armed -> disarm, with a fault",
    )
    resume_frames: int = Field(
        3, ge=1, description="frames; confirmed good frames needed to resume after a hold"
    )
    manual_thrust_scale_n: float | None = Field(
        None, gt=0, allow_inf_nan=False,
        description="N per side for full manual surge; None: min(25, thruster max_n)",
    )
    keep_in: KeepInSettings = KeepInSettings()

    @model_validator(mode="after")
    def _check_order(self) -> SafetySettings:
        if self.disarm_timeout_s <= self.heartbeat_timeout_s:
            raise ValueError(
                f"safety.disarm_timeout_s ({self.disarm_timeout_s}) must be greater than"
                f" safety.heartbeat_timeout_s ({self.heartbeat_timeout_s})"
            )
        if self.manual_timeout_s > self.disarm_timeout_s:
            raise ValueError(
                f"safety.manual_timeout_s ({self.manual_timeout_s}) must be <="
                f" safety.disarm_timeout_s ({self.disarm_timeout_s})"
            )
        if self.stall_disarm_s < self.max_frame_age_s:
            raise ValueError(
                f"safety.stall_disarm_s ({self.stall_disarm_s}) must be >="
                f" safety.max_frame_age_s ({self.max_frame_age_s})"
            )
        return self


class Settings(BaseSettings):
    """All of usvdash's settings. Sections: vehicle, sim, pipeline, control, safety, api, recording."""

    model_config = SettingsConfigDict(
        env_prefix="USVDASH_", env_nested_delimiter="__", extra="forbid", validate_assignment=True
    )

    vehicle: VehicleSettings = VehicleSettings()
    sim: SimSettings = SimSettings()
    pipeline: PipelineSettings = PipelineSettings()
    control: ControlSettings = ControlSettings()
    api: ApiSettings = ApiSettings()
    safety: SafetySettings = SafetySettings()
    recording: RecordingSettings = RecordingSettings()

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        # Environment wins over the YAML file (passed as init values).
        return (env_settings, init_settings)

    @property
    def simulated_vehicle(self) -> VehicleSettings:
        """The boat the simulator simulates: ``sim.vehicle`` when given, else ``vehicle``."""
        return self.sim.vehicle or self.vehicle

    @model_validator(mode="after")
    def _check_plugins(self) -> Settings:
        """Plug-in names and parameters against their registries, so a typo fails at load."""
        if _CHECK_PLUGINS.get():
            from usvdash.plugin_settings import check_plugin_settings

            check_plugin_settings(self)
        return self



_CHECK_PLUGINS: ContextVar[bool] = ContextVar("usvdash_check_plugins", default=True)
"""False only inside ``load_settings`` while overrides are still to be applied."""


def load_settings(path: str | Path | None = None, **overrides: Any) -> Settings:
    """Settings from a YAML file (or ``$USVDASH_CONFIG``), environment, then ``overrides``.

    Raises ConfigError naming the bad field and the reason.
    """
    path = path or os.environ.get("USVDASH_CONFIG")
    data: dict[str, Any] = {}
    if path:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"settings file '{p}' not found")
        loaded = yaml.safe_load(p.read_text()) or {}
        if not isinstance(loaded, dict):
            raise ConfigError(f"settings file '{p}' must hold a mapping at the top level")
        data = loaded
    # With overrides, plug-ins are checked once, after all of them: a source and its
    # parameters given as two overrides must not fail in between.
    token = _CHECK_PLUGINS.set(not overrides)
    try:
        settings = Settings(**data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from None
    finally:
        _CHECK_PLUGINS.reset(token)
    return with_overrides(settings, overrides) if overrides else settings


def with_override(settings: Settings, dotted: str, value: Any) -> Settings:
    """A copy of ``settings`` with one dotted field (``sim.sea.state``) replaced and validated."""
    return with_overrides(settings, {dotted: value})


def with_overrides(settings: Settings, overrides: dict[str, Any]) -> Settings:
    """A copy of ``settings`` with dotted fields replaced, validated once, all together."""
    dumped = settings.model_dump()
    for dotted, value in overrides.items():
        parts = dotted.replace("__", ".").split(".")
        node = dumped
        for part in parts[:-1]:
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"setting '{dotted}' unknown (no section '{part}')")
            node = node[part]
        if parts[-1] not in node:
            raise ConfigError(f"setting '{dotted}' unknown; '{'.'.join(parts[:-1]) or 'root'}' has: "
                              f"{', '.join(sorted(node))}")
        node[parts[-1]] = value
    try:
        return Settings.model_validate(dumped)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from None


def format_validation_error(exc: ValidationError) -> str:
    """One line per problem: ``sim.camera.width_px: Input should be less than or equal to 1920``."""
    lines = []
    for err in exc.errors():
        cause = (err.get("ctx") or {}).get("error")
        if isinstance(cause, ConfigError):  # a validator's own message already names the field
            lines.append(str(cause))
            continue
        loc = ".".join(str(p) for p in err["loc"])
        lines.append(f"{loc}: {err['msg']} (got {err.get('input')!r})")
    return "; ".join(lines)
