"""The embedded world: the USV, the target and distractor boats, waves, wind, current, sensors.

One object that the live loop, the trials and the data-set writer all step. Every random
process draws from its own child of ``SeedSequence(seed)``, so the same seed gives the same
run, frame for frame, however often the sensors are read.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from usvdash.config import ColregRule, SimSettings, VehicleSettings
from usvdash.errors import ConfigError, check_choice
from usvdash.sim import camera as cam
from usvdash.sim.clearance import circle_clearance, polygon_clearance, rectangle
from usvdash.sim.dynamics import HullParams, State, ThrusterModel, rk4_step
from usvdash.sim.obstacles import Obstacle, hull_corners, make_obstacle, vessel_boat
from usvdash.sim.scan import Scanner, Shapes, polygon_segments, rectangle_corners
from usvdash.sim.scenes import scene
from usvdash.sim.sensors import Dvl, Imu, Lidar
from usvdash.sim.target import Boat, make_distractors, make_target
from usvdash.sim.visibility import VISIBILITIES, resolve
from usvdash.sim.waves import SEA_STATES, HullMotion, WaveField
from usvdash.sim.wind import WindModel
from usvdash.types import (
    Box,
    CameraFrame,
    CameraIntrinsics,
    DvlReading,
    ImuReading,
    LaserScan,
    LidarReading,
    TargetState,
    Thrust,
    VehicleState,
    Visibility,
    wrap_angle,
)

_STREAMS = ("waves", "wind", "target", "distractors", "lidar", "imu", "dvl", "render", "scan")
"""One seeded stream each; new ones go at the END so the others keep their seeds."""


class World:
    """The simulated sea around one USV (contract in docs/simulator.md).

    Args:
        settings: the ``sim`` section of the settings.
        seed: overrides ``settings.seed`` when given.
        vehicle: the simulated boat; default ``settings.vehicle``, else the reference boat
            (``Settings.simulated_vehicle`` resolves it from the whole settings).
    """

    def __init__(
        self, settings: SimSettings, seed: int | None = None, *, vehicle: VehicleSettings | None = None
    ) -> None:
        self.settings = settings
        self.vehicle = vehicle or settings.vehicle or VehicleSettings()
        self._env: dict[str, Any] = {}
        self.reset(seed)

    # ------------------------------------------------------------------ set-up
    def reset(self, seed: int | None = None) -> None:
        """Back to the start (USV at the origin heading east); runtime environment changes stay."""
        s = self.settings
        self.seed = s.seed if seed is None else int(seed)
        rngs = dict(zip(_STREAMS, (np.random.default_rng(c) for c in
                                   np.random.SeedSequence(self.seed).spawn(len(_STREAMS))), strict=True))
        self._rngs = rngs
        self.hull = HullParams.from_settings(self.vehicle)
        self.thrusters = ThrusterModel(self.vehicle.thrusters)
        self._cmd = Thrust.zero()
        self._state: State = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._t_s = 0.0
        self._phases = tuple(float(p) for p in rngs["waves"].uniform(0.0, 2.0 * math.pi, 3))
        self.current_m_s = (float(s.sea.current_m_s[0]), float(s.sea.current_m_s[1]))
        self.motion = HullMotion(s.sea)
        self.waves = WaveField.from_settings(s.sea, self._phases)
        self.wind = WindModel(s.wind, self.vehicle, rngs["wind"])
        self.target_boat: Boat = make_target(s.target, rngs["target"])
        self.distractors: list[Boat] = make_distractors(s.target, rngs["distractors"])
        sc = scene(s.target)
        self.obstacles: list[Obstacle] = [make_obstacle(o) for o in (*sc.obstacles, *s.obstacles)]
        self.vessels: list[Boat] = [vessel_boat(v) for v in (*sc.vessels, *s.vessels)]
        self.vessel_rules: list[ColregRule | None] = [sc.rule] * len(sc.vessels) + [None] * len(s.vessels)
        self.still_boats: list[Boat] = [b for o in self.obstacles for b in o.boats]
        self._static_circles = [c for o in self.obstacles for c in o.circles]
        self._static_segments = [polygon_segments(p) for o in self.obstacles for p in o.polygons]
        self._obstacle_geometry = [(o.circles, [p.tolist() for p in o.polygons]) for o in self.obstacles]
        self._lidar = Lidar(s.lidar, rngs["lidar"])
        self._lidar_last: LidarReading | None = None
        self._scanner = Scanner(s.lidar, rngs["scan"])
        self._scan_last: LaserScan | None = None
        self._imu = Imu(s.imu, rngs["imu"])
        self._dvl = Dvl(s.dvl, rngs["dvl"])
        self.intrinsics = CameraIntrinsics.from_hfov(s.camera.width_px, s.camera.height_px, s.camera.hfov_deg)
        # Names checked by check_choice at run time (set_environment takes plain strings).
        self._sea_state: str = s.sea.state
        self._visibility: str = s.visibility.kind
        self._visibility_m = s.visibility.visibility_m
        self._renderer: Any = None
        env, self._env = self._env, {}
        if env:
            self.set_environment(**env)

    # ------------------------------------------------------------------ time
    @property
    def t_s(self) -> float:
        return self._t_s

    def step(self, thrust: Thrust, duration_s: float) -> None:
        """Hold ``thrust`` (commanded per side) for ``duration_s``, integrating at ``<= dt_s``."""
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ConfigError(f"duration_s must be a finite number >= 0, got {duration_s!r}")
        if duration_s == 0.0:
            return
        self._cmd = thrust
        n = max(1, math.ceil(duration_s / self.settings.dt_s - 1e-9))
        h = duration_s / n
        cl, cr = float(thrust.left_n), float(thrust.right_n)
        hull, current, wind, motion, waves = self.hull, self.current_m_s, self.wind, self.motion, self.waves
        boats = [self.target_boat, *self.distractors, *self.vessels]
        state, t = self._state, self._t_s
        for _ in range(n):
            tl, tr = self.thrusters.update(cl, cr, h)
            wind.gusts.step(h)
            ext = wind.force_body(state[2], state[3], state[4])
            state = rk4_step(state, h, hull, tl, tr, ext, current)
            motion.step(waves, state[0], state[1], state[2], t, h)
            for boat in boats:
                boat.step(t, h)
            t += h
        self._state, self._t_s = state, t

    def place_usv(self, x_m: float, y_m: float, psi_rad: float, u_m_s: float = 0.0,
                  v_m_s: float = 0.0, r_rad_s: float = 0.0) -> None:
        """Put the USV where another physics (an autopilot's SITL) says it is; the camera, the
        truth and the clearances follow. ``step`` still moves the other boats."""
        values = (x_m, y_m, psi_rad, u_m_s, v_m_s, r_rad_s)
        if not all(math.isfinite(float(v)) for v in values):
            raise ConfigError(f"place_usv needs finite values, got {values!r}")
        self._state = (float(x_m), float(y_m), wrap_angle(float(psi_rad)), float(u_m_s),
                       float(v_m_s), float(r_rad_s))

    # ------------------------------------------------------------------ truth
    @property
    def usv(self) -> VehicleState:
        x, y, psi, u, v, r = self._state
        return VehicleState(x, y, wrap_angle(psi), u, v, r, self.motion.roll_rad, self.motion.pitch_rad, self._t_s)

    @property
    def target(self) -> TargetState:
        return self.target_boat.state()

    @property
    def applied_thrust(self) -> Thrust:
        return Thrust(self.thrusters.left_n, self.thrusters.right_n)

    @property
    def heave_m(self) -> float:
        return self.motion.heave_m

    def camera_pose(self) -> cam.CameraPose:
        x, y, psi = self._state[:3]
        m = self.motion
        return cam.CameraPose.of_vehicle(x, y, psi, m.heave_m, m.roll_rad, m.pitch_rad,
                                         self.settings.camera.mount_height_m)

    def boat_points(self, boat: Boat) -> tuple[cam.BoatMesh, np.ndarray, np.ndarray]:
        """Mesh and world points (hull, cabin) of a boat riding the waves."""
        mesh = cam.boat_mesh(boat.look)
        z = 0.0 if boat.look.shape == "box" else self.waves.elevation_slope(boat.x_m, boat.y_m, self._t_s)[0]
        return (mesh, cam.place(mesh.hull, boat.x_m, boat.y_m, boat.psi_rad, z),
                cam.place(mesh.cabin, boat.x_m, boat.y_m, boat.psi_rad, z))

    def ground_truth_box(self) -> tuple[Box | None, Visibility]:
        """The target's box in the current camera image and its visibility, without rendering."""
        _, hull, cabin = self.boat_points(self.target_boat)
        uv, depth = cam.project(np.vstack([hull, cabin]), self.camera_pose(), self.intrinsics)
        box, vis, _ = cam.box_and_visibility(uv, depth, self.intrinsics.width_px, self.intrinsics.height_px)
        return box, vis

    def render(self, *, include_boats: bool = True) -> CameraFrame:
        """The camera image with ground truth (box, visibility, attitude).

        ``include_boats=False`` renders the empty sea (tests measure the boats against it).
        """
        if self._renderer is None:
            from usvdash.sim.render import Renderer  # heavy tables: built on first use

            self._renderer = Renderer(self.settings, self.intrinsics, self._rngs["render"])
            self._renderer.set_visibility(*resolve(self._visibility, self._visibility_m))
        return self._renderer.render(self, include_boats=include_boats)

    def render_with_cover(self) -> tuple[CameraFrame, float]:
        """``render()`` plus the visible fraction of the target (0..1, for GOT-10k cover labels)."""
        frame = self.render()
        return frame, self._renderer.last_visible_fraction

    # ------------------------------------------------------------------ sensors
    def lidar(self) -> LidarReading:
        """The latest scan: a new one only every ``1 / sim.lidar.rate_hz`` of sim time."""
        last = self._lidar_last
        if last is not None and self._t_s - last.t_s < 1.0 / self.settings.lidar.rate_hz - 1e-9:
            return last
        t = self.target_boat
        self._lidar_last = self._lidar.read(self.usv, (t.x_m, t.y_m), [(b.x_m, b.y_m) for b in self.distractors])
        return self._lidar_last

    def scan(self) -> LaserScan:
        """The latest planar sweep (``sim.lidar``): a new one every ``1 / rate_hz`` of sim time.

        Beams return from the target, distractors, vessels and static obstacles (hull rectangles,
        buoy circles, pier boxes), with spray clutter scaled by ``spray_level()``.
        """
        last = self._scan_last
        if last is not None and self._t_s - last.t_s < 1.0 / self.settings.lidar.rate_hz - 1e-9:
            return last
        x, y, psi = self._state[:3]
        self._scan_last = self._scanner.sweep(x, y, psi, self._t_s, self.shapes(), self.spray_level())
        return self._scan_last

    def shapes(self) -> Shapes:
        """Everything the scan can hit now, in the world frame."""
        moving = [polygon_segments(hull_corners(b)) for b in (self.target_boat, *self.distractors, *self.vessels)]
        return Shapes.build(self._static_circles, [*self._static_segments, *moving], outlines=True)

    def spray_level(self) -> float:
        """How much spray the LiDAR sees: ``(severity - 1) x wave amplitude / 0.19 m``, in [0, 3].

        0 in calm and moderate seas (severity 1), 1 in the ``storm`` preset, up to 3 when rough.
        """
        return min(3.0, max(0.0, self.motion.severity - 1.0) * self.waves.amplitude_m / 0.19)

    def usv_corners(self) -> np.ndarray:
        """The USV's hull footprint (length x beam rectangle) in the world, ``(4, 2)``."""
        x, y, psi = self._state[:3]
        return rectangle_corners(x, y, psi, self.vehicle.length_m, self.vehicle.beam_m)

    def clearances(self, footprint: np.ndarray | None = None) -> dict[str, Any]:
        """True hull-to-hull gaps (m) from the USV (or ``footprint``, ``(4, 2)`` world corners)
        to the target, each obstacle and each vessel."""
        if footprint is None:
            x, y, psi = self._state[:3]
            usv = rectangle(x, y, psi, self.vehicle.length_m, self.vehicle.beam_m)
        else:
            usv = footprint.tolist()

        def hull(b: Boat) -> list[tuple[float, float]]:
            return rectangle(b.x_m, b.y_m, b.psi_rad, b.look.length_m, b.look.beam_m)

        obstacles = [min([circle_clearance(usv, *c) for c in circles] + [polygon_clearance(usv, p) for p in polys])
                     for circles, polys in self._obstacle_geometry]
        return {
            "target_m": polygon_clearance(usv, hull(self.target_boat)),
            "obstacles_m": obstacles,
            "vessels_m": [polygon_clearance(usv, hull(v)) for v in self.vessels],
        }

    def imu(self) -> ImuReading:
        return self._imu.read(self.usv)

    def dvl(self) -> DvlReading:
        return self._dvl.read(self.usv, self.current_m_s)

    # ------------------------------------------------------------------ environment
    def set_environment(self, *, sea_state: str | None = None, wind_m_s: float | Sequence[float] | None = None,
                        gust_sigma_m_s: float | None = None, visibility: str | None = None,
                        visibility_m: float | None = None, severity: float | None = None) -> None:
        """Change the weather at run time (the dashboard's sliders); ConfigError on bad values.

        ``wind_m_s`` is either a speed (keeps the current direction; from the north-west
        quadrant like the paper's wind when there is none yet) or an ``(x, y[, z])`` vector.
        ``visibility_m`` applies to the (new or current) visibility kind.
        """
        if sea_state is not None:
            check_choice("sea state", sea_state, SEA_STATES)
        if visibility is not None:
            check_choice("visibility", visibility, VISIBILITIES)
        if gust_sigma_m_s is not None and not (math.isfinite(gust_sigma_m_s) and 0 <= gust_sigma_m_s <= 20):
            raise ConfigError(f"gust_sigma_m_s must be in [0, 20] m/s, got {gust_sigma_m_s!r}")
        if severity is not None and not (math.isfinite(severity) and 0 <= severity <= 10):
            raise ConfigError(f"severity must be in [0, 10], got {severity!r}")
        wind_xy = self._wind_vector(wind_m_s) if wind_m_s is not None else None
        vis_kind = visibility or self._visibility
        if visibility is not None or visibility_m is not None:
            resolve(vis_kind, visibility_m)  # validates visibility_m
        # All valid: apply.
        if sea_state is not None:
            self._sea_state = sea_state
            sea = self.settings.sea.model_copy(update={"state": sea_state, "gain": None, "period_s": None})
            self.waves = WaveField.from_settings(sea, self._phases)
            self._env["sea_state"] = sea_state
        if wind_xy is not None:
            self.wind.mean_x, self.wind.mean_y = wind_xy
            self._env["wind_m_s"] = wind_xy
        if gust_sigma_m_s is not None:
            self.wind.gusts.sigma_m_s = float(gust_sigma_m_s)
            self._env["gust_sigma_m_s"] = float(gust_sigma_m_s)
        if severity is not None:
            self.motion.severity = float(severity)
            self._env["severity"] = float(severity)
        if visibility is not None or visibility_m is not None:
            if visibility is not None and visibility_m is None:
                self._visibility_m = None
            if visibility_m is not None:
                self._visibility_m = float(visibility_m)
            self._visibility = vis_kind
            self._env["visibility"], self._env["visibility_m"] = vis_kind, self._visibility_m
            if self._renderer is not None:
                self._renderer.set_visibility(*resolve(self._visibility, self._visibility_m))

    def _wind_vector(self, wind_m_s: float | Sequence[float]) -> tuple[float, float]:
        if isinstance(wind_m_s, int | float):
            speed = float(wind_m_s)
            if not (math.isfinite(speed) and 0 <= speed <= 40):
                raise ConfigError(f"wind_m_s must be a speed in [0, 40] m/s or an (x, y) vector, got {wind_m_s!r}")
            mx, my = self.wind.mean_x, self.wind.mean_y
            norm = math.hypot(mx, my)
            if norm <= 1e-9:  # no wind yet: the paper's direction, [1.5, -5.0]
                mx, my, norm = 1.5, -5.0, math.hypot(1.5, -5.0)
            ux, uy = mx / norm, my / norm
            return speed * ux, speed * uy
        vec = [float(c) for c in wind_m_s]
        if len(vec) not in (2, 3) or not all(math.isfinite(c) for c in vec) or math.hypot(vec[0], vec[1]) > 40:
            raise ConfigError(f"wind_m_s vector must be (x, y[, z]) with speed <= 40 m/s, got {wind_m_s!r}")
        return vec[0], vec[1]

    def environment(self) -> dict[str, Any]:
        """The current weather, JSON-able (wind as speed plus vector)."""
        wx, wy = self.wind.mean_x, self.wind.mean_y
        vis_m = resolve(self._visibility, self._visibility_m)[1]
        return {
            "sea_state": self._sea_state,
            "wind_m_s": math.hypot(wx, wy),
            "wind_vector_m_s": [wx, wy, 0.0],
            "gust_sigma_m_s": self.wind.gusts.sigma_m_s,
            "visibility": self._visibility,
            "visibility_m": vis_m,
            "severity": self.motion.severity,
        }
