"""Core value types shared by perception, guidance, control, the simulator and the API.

Conventions (docs/architecture.md):
- SI units, with the unit in the field name (``range_m``, ``psi_rad``, ``t1_n``).
- World frame: x east, y north, z up; heading ``psi`` counter-clockwise from +x.
- Image: origin top-left, x right, y down; boxes are ``(x, y, w, h)`` in pixels, top-left corner.
- A target right of the image centre has a NEGATIVE bearing (clockwise of the bow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

Visibility = Literal["visible", "partly_out_of_view", "out_of_view", "too_small"]
"""Ground-truth visibility state of the target in a rendered camera frame."""

Verdict = Literal["none", "tracking", "doubtful", "lost"]
"""The loss detector's verdict on the track, what the supervisor gates on. none: no target
selected; tracking: the loss detector is happy; doubtful: some frames looked bad but no loss yet;
lost: the loss detector declared the target lost."""
VERDICTS: tuple[str, ...] = get_args(Verdict)

GateMode = Literal["estop", "idle", "manual", "auto", "coast", "hold", "stale", "range"]
"""What the supervisor's gate decided this period (rules: docs/safety.md)."""
GATE_MODES: tuple[str, ...] = get_args(GateMode)


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)  # in [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in image pixels: top-left corner ``(x, y)``, width and height."""

    x: float
    y: float
    w: float
    h: float

    @property
    def center(self) -> tuple[float, float]:
        """Geometric centre ``(x + w/2, y + h/2)`` in pixels."""
        return (self.x + 0.5 * self.w, self.y + 0.5 * self.h)

    @property
    def area(self) -> float:
        return max(self.w, 0.0) * max(self.h, 0.0)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.x, self.y, self.w, self.h)

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in self.as_tuple())

    @classmethod
    def from_corners(cls, x0: float, y0: float, x1: float, y1: float) -> Box:
        """Box from any two opposite corners (order-independent)."""
        return cls(min(x0, x1), min(y0, y1), abs(x1 - x0), abs(y1 - y0))

    @classmethod
    def from_normalized(
        cls, x0: float, y0: float, x1: float, y1: float, width_px: int, height_px: int
    ) -> Box:
        """Box from normalized 0..1 corners (QGroundControl / MAVLink track-rectangle style)."""
        return cls.from_corners(x0 * width_px, y0 * height_px, x1 * width_px, y1 * height_px)

    def iou(self, other: Box) -> float:
        """Continuous intersection over union; 0 when either box is empty."""
        ix = max(0.0, min(self.x + self.w, other.x + other.w) - max(self.x, other.x))
        iy = max(0.0, min(self.y + self.h, other.y + other.h) - max(self.y, other.y))
        inter = ix * iy
        union = self.area + other.area - inter
        # rounding of (y + h) - y can make inter exceed the area by an ulp: clamp to [0, 1]
        return min(1.0, inter / union) if union > 0 else 0.0


@dataclass(frozen=True)
class TrackResult:
    """One tracker update: the box (None when the tracker has no estimate), a score, and ok."""

    box: Box | None
    score: float
    ok: bool


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels, and OpenCV's distortion coefficients (none: ideal lens)."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    dist_coeffs: tuple[float, ...] = ()

    @classmethod
    def from_hfov(cls, width_px: int, height_px: int, hfov_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the centre, ``fx = (W/2) / tan(HFOV/2)``."""
        fx = (width_px / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width_px, height_px, fx, fx, width_px / 2.0, height_px / 2.0)

    @property
    def hfov_rad(self) -> float:
        """The horizontal field of view, the inverse of ``from_hfov``."""
        return 2.0 * math.atan2(0.5 * self.width_px, self.fx_px)


@dataclass(frozen=True)
class VehicleState:
    """What the controller sees of the USV (from IMU + DVL, or the simulator's truth).

    ``psi_rad`` is the heading (CCW from east), ``u_m_s`` surge speed, ``r_rad_s`` yaw rate.
    """

    x_m: float = 0.0
    y_m: float = 0.0
    psi_rad: float = 0.0
    u_m_s: float = 0.0
    v_m_s: float = 0.0
    r_rad_s: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    t_s: float = 0.0
    u_water_m_s: float | None = None
    """Surge through the water when the navigation gives it (drag feed-forward); None: unknown."""

    def is_finite(self) -> bool:
        return all(
            math.isfinite(v)
            for v in (self.x_m, self.y_m, self.psi_rad, self.u_m_s, self.v_m_s, self.r_rad_s)
        )


@dataclass(frozen=True)
class TargetState:
    """Ground truth of the target boat in the world frame."""

    x_m: float
    y_m: float
    psi_rad: float
    u_m_s: float


@dataclass(frozen=True)
class Setpoint:
    """What guidance asks of the controller: a heading and a surge speed."""

    psi_rad: float
    u_m_s: float


@dataclass(frozen=True)
class Wrench:
    """Controller output: total thrust ``t1_n`` (surge) and differential thrust ``t2_n`` (yaw).

    ``T_L = T1/2 - T2/2`` and ``T_R = T1/2 + T2/2``, so positive ``t2_n`` turns left.
    """

    t1_n: float
    t2_n: float


@dataclass(frozen=True)
class Thrust:
    """Per-thruster force commands in newtons (positive pushes the boat forward)."""

    left_n: float
    right_n: float

    @classmethod
    def zero(cls) -> Thrust:
        return cls(0.0, 0.0)


@dataclass(frozen=True)
class ImuReading:
    """Attitude and yaw rate as an IMU reports them (noise and bias included)."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    yaw_rate_rad_s: float
    t_s: float = 0.0


@dataclass(frozen=True)
class DvlReading:
    """Surge speed over ground from the DVL (bottom track), and surge and sway through the water
    (water track; sway > 0 to the left, as the body frame)."""

    u_m_s: float
    t_s: float = 0.0
    u_water_m_s: float | None = None
    v_water_m_s: float | None = None


@dataclass(frozen=True)
class LidarReading:
    """Range and bearing to the target; both None when it is outside R_max, the FOV, or dropped.

    ``bearing_rad`` is in the body frame, positive to the left (CCW), like the heading.
    ``obstacles`` lists ``(range_m, bearing_rad)`` of other returns (distractor boats).
    """

    range_m: float | None
    bearing_rad: float | None
    obstacles: tuple[tuple[float, float], ...] = ()
    t_s: float = 0.0


@dataclass(frozen=True)
class CameraFrame:
    """A camera image (BGR uint8, H x W x 3) with its time stamp and, in simulation, ground truth."""

    image: np.ndarray
    t_s: float
    intrinsics: CameraIntrinsics
    gt_box: Box | None = None
    visibility: Visibility | None = None
    roll_rad: float = 0.0
    pitch_rad: float = 0.0


@dataclass(frozen=True, eq=False)
class LaserScan:
    """One sweep of a planar LiDAR in the body frame (x forward, y left, z up).

    Beam ``i`` points at ``angle_min_rad + i * angle_step_rad`` (> 0 left of the bow, like every
    body bearing here) and ``ranges_m[i]`` is its return in metres; NaN means no return (open
    water, a dropout, or beyond ``range_max_m``). ``t_s`` is the sweep's time on the loop's clock.
    """

    t_s: float
    angle_min_rad: float
    angle_step_rad: float
    ranges_m: np.ndarray
    range_min_m: float
    range_max_m: float

    def __post_init__(self) -> None:
        r = np.asarray(self.ranges_m, dtype=np.float32)
        if r.ndim != 1:
            raise ValueError(f"LaserScan.ranges_m must be one-dimensional, got shape {r.shape}")
        if not (math.isfinite(self.angle_step_rad) and self.angle_step_rad > 0):
            raise ValueError(f"LaserScan.angle_step_rad must be > 0, got {self.angle_step_rad!r}")
        r.setflags(write=False)
        object.__setattr__(self, "ranges_m", r)

    @property
    def n_beams(self) -> int:
        return int(self.ranges_m.shape[0])

    def angles_rad(self) -> np.ndarray:
        """The beam angles (rad, body frame, > 0 left)."""
        return self.angle_min_rad + self.angle_step_rad * np.arange(self.n_beams, dtype=np.float64)

    def valid(self) -> np.ndarray:
        """Mask of beams with a return inside ``[range_min_m, range_max_m]``."""
        r = self.ranges_m
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r >= self.range_min_m) & (r <= self.range_max_m)

    def points_body(self) -> np.ndarray:
        """The returns as an ``(n, 2)`` array of body-frame points (x forward, y left), metres."""
        ok = self.valid()
        a, r = self.angles_rad()[ok], self.ranges_m[ok].astype(np.float64)
        return np.column_stack((r * np.cos(a), r * np.sin(a)))


NavField = Literal["attitude", "speed", "position", "range", "scan"]
"""The groups of a ``NavState`` that carry their own age (each comes from its own sensor)."""


@dataclass(frozen=True)
class NavState:
    """What the boat knows of itself and its surroundings at ``t_s`` (the world backend's clock).

    Attitude (heading ``psi_rad`` CCW from east, yaw rate, roll, pitch) from an IMU or autopilot;
    ``u_m_s`` surge through the water (DVL, or speed over ground when nothing better exists),
    ``sog_m_s`` speed over ground when known; ``stw_m_s`` surge through the water when a
    water-track DVL or a log gives it (controllers use it for the drag feed-forward);
    ``sway_water_m_s`` sway through the water (DVL water track, > 0 to the left) when known
    (``usvdash identify`` fits the sway-yaw model with it);
    ``x_m``/``y_m`` position when known; the range
    sensor's target return (``range_m`` and its body bearing, > 0 left) and other returns
    ``obstacles`` as ``(range_m, bearing_rad)``. ``ages_s`` gives each group's age in seconds
    (missing = never received); ``fault`` is None while the source is healthy.
    """

    t_s: float
    psi_rad: float
    r_rad_s: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    u_m_s: float = 0.0
    sog_m_s: float | None = None
    stw_m_s: float | None = None
    sway_water_m_s: float | None = None
    x_m: float | None = None
    y_m: float | None = None
    range_m: float | None = None
    range_bearing_rad: float | None = None
    obstacles: tuple[tuple[float, float], ...] = ()
    ages_s: tuple[tuple[NavField, float], ...] = ()
    fault: str | None = None
    scan: LaserScan | None = None
    """The newest LiDAR sweep (age under ``"scan"``); None where no scanning sensor exists."""

    def age_s(self, field: NavField) -> float | None:
        """Age of one group in seconds, None when it was never received."""
        return dict(self.ages_s).get(field)

    @property
    def healthy(self) -> bool:
        """Attitude and speed are present and finite, and the source reports no fault."""
        return self.fault is None and all(
            math.isfinite(v) for v in (self.psi_rad, self.r_rad_s, self.u_m_s)
        )

    def vehicle_state(self) -> VehicleState:
        """The controller's view of the boat."""
        return VehicleState(
            x_m=self.x_m or 0.0, y_m=self.y_m or 0.0, psi_rad=self.psi_rad, u_m_s=self.u_m_s,
            r_rad_s=self.r_rad_s, roll_rad=self.roll_rad, pitch_rad=self.pitch_rad, t_s=self.t_s,
            u_water_m_s=self.stw_m_s,
        )

    @classmethod
    def from_readings(cls, imu: ImuReading, dvl: DvlReading, lidar: LidarReading,
                      t_s: float | None = None) -> NavState:
        """A navigation state from the simulator-style sensor readings (all fresh)."""
        fresh: tuple[tuple[NavField, float], ...] = (("attitude", 0.0), ("speed", 0.0))
        if lidar.range_m is not None:
            fresh += (("range", 0.0),)
        return cls(
            t_s=imu.t_s if t_s is None else t_s, psi_rad=imu.yaw_rad, r_rad_s=imu.yaw_rate_rad_s,
            roll_rad=imu.roll_rad, pitch_rad=imu.pitch_rad, u_m_s=dvl.u_m_s,
            stw_m_s=dvl.u_water_m_s, sway_water_m_s=dvl.v_water_m_s, range_m=lidar.range_m,
            range_bearing_rad=lidar.bearing_rad,
            obstacles=lidar.obstacles, ages_s=fresh,
        )
