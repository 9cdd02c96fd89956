"""The target boat (and distractor boats): simple dynamics following a scenario's path.

Each boat is a unicycle with a rate-limited heading loop and a first-order speed lag:

    psi' = clip(k_psi wrap(psi_d - psi), -r_max, r_max),   u' = (u_d - u) / tau_u
    x' = u cos(psi),   y' = u sin(psi)

A scenario (``line``, ``triangle``, ``circle``, ``waypoints``, ``evasive``, and the obstacle and
encounter scenes of ``usvdash.sim.scenes``) only supplies ``(psi_d, u_d)``; the registry below
maps its name to a factory.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from usvdash.config import TargetSettings
from usvdash.errors import ConfigError, check_choice
from usvdash.sim.scenes import SCENES, scene
from usvdash.types import TargetState, wrap_angle

HEADING_GAIN_1_S = 1.5
WAYPOINT_RADIUS_M = 2.0


class Path:
    """Asks for a heading and speed given the boat's state and the time."""

    def command(self, boat: Boat, t_s: float) -> tuple[float, float]:
        raise NotImplementedError


class Straight(Path):
    def __init__(self, psi_rad: float, speed_m_s: float) -> None:
        self.psi_rad, self.speed_m_s = psi_rad, speed_m_s

    def command(self, boat: Boat, t_s: float) -> tuple[float, float]:
        return self.psi_rad, self.speed_m_s


class Circle(Path):
    """Constant turn ``r = u / R`` (CCW), written as a heading lead ``psi + r / k_psi``."""

    def __init__(self, radius_m: float, speed_m_s: float) -> None:
        self.radius_m, self.speed_m_s = radius_m, speed_m_s

    def command(self, boat: Boat, t_s: float) -> tuple[float, float]:
        r = boat.u_m_s / self.radius_m
        return boat.psi_rad + r / HEADING_GAIN_1_S, self.speed_m_s


class Waypoints(Path):
    """Line-of-sight to each point in turn, looping; next point inside 2 m."""

    def __init__(self, points: list[tuple[float, float]], speed_m_s: float) -> None:
        if len(points) < 2:
            raise ConfigError(
                f"sim.target.waypoints_m needs at least 2 points for this scenario, got {len(points)}"
            )
        self.points, self.speed_m_s, self.index = points, speed_m_s, 0

    def command(self, boat: Boat, t_s: float) -> tuple[float, float]:
        px, py = self.points[self.index]
        if math.hypot(px - boat.x_m, py - boat.y_m) < WAYPOINT_RADIUS_M:
            self.index = (self.index + 1) % len(self.points)
            px, py = self.points[self.index]
        return math.atan2(py - boat.y_m, px - boat.x_m), self.speed_m_s


class Evasive(Path):
    """Legs of random (exponential) length; each turns 30-120 deg either way and changes speed."""

    def __init__(self, speed_m_s: float, mean_leg_s: float, rng: np.random.Generator) -> None:
        self.base_speed, self.mean_leg_s, self.rng = speed_m_s, mean_leg_s, rng
        self.psi_d, self.speed_m_s, self.next_t_s = 0.0, speed_m_s, float(rng.exponential(mean_leg_s))

    def command(self, boat: Boat, t_s: float) -> tuple[float, float]:
        if t_s >= self.next_t_s:
            turn = float(self.rng.uniform(math.radians(30), math.radians(120)))
            self.psi_d = wrap_angle(self.psi_d + turn * (1 if self.rng.random() < 0.5 else -1))
            self.speed_m_s = self.base_speed * float(self.rng.uniform(0.5, 1.8))
            self.next_t_s = t_s + 0.5 + float(self.rng.exponential(self.mean_leg_s))
        return self.psi_d, self.speed_m_s


def _triangle(t: TargetSettings, x0: float, y0: float, rng: np.random.Generator) -> Path:
    side = t.triangle_side_m
    pts = [(x0 + side, y0), (x0 + 0.5 * side, y0 + side * math.sqrt(3) / 2), (x0, y0)]
    return Waypoints(pts, t.speed_m_s)


def _scene_path(t: TargetSettings, x0: float, y0: float, rng: np.random.Generator) -> Path:
    """Obstacle and encounter scenarios: the scene's waypoints, else straight east."""
    points = scene(t).waypoints_m
    return Waypoints(list(points), t.speed_m_s) if points else Straight(0.0, t.speed_m_s)


SCENARIO_FACTORIES: dict[str, Callable[[TargetSettings, float, float, np.random.Generator], Path]] = {
    "line": lambda t, x0, y0, rng: Straight(0.0, t.speed_m_s),
    "triangle": _triangle,
    "circle": lambda t, x0, y0, rng: Circle(t.circle_radius_m, t.speed_m_s),
    "waypoints": lambda t, x0, y0, rng: Waypoints(list(t.waypoints_m), t.speed_m_s),
    "evasive": lambda t, x0, y0, rng: Evasive(t.speed_m_s, t.evasive_leg_s, rng),
    **{name: _scene_path for name in SCENES},
}
SCENARIOS: tuple[str, ...] = tuple(SCENARIO_FACTORIES)


@dataclass(frozen=True)
class BoatLook:
    """What the renderer needs: size (m) and colours (BGR)."""

    length_m: float
    beam_m: float
    freeboard_m: float
    cabin_height_m: float
    hull_bgr: tuple[int, int, int]
    cabin_bgr: tuple[int, int, int]
    shape: Literal["boat", "buoy", "box"] = "boat"
    """``boat``: hull with a pointed bow and a cabin; ``buoy``: a tapered post with a top mark;
    ``box``: a plain block (piers), fixed at the waterline."""


class Boat:
    """A boat on a path; floats only (stepped every ``dt``)."""

    def __init__(self, x_m: float, y_m: float, psi_rad: float, path: Path, look: BoatLook,
                 turn_rate_max_rad_s: float, speed_tau_s: float) -> None:
        self.x_m, self.y_m, self.psi_rad, self.u_m_s = x_m, y_m, psi_rad, 0.0
        self.path, self.look = path, look
        self.r_max, self.tau = turn_rate_max_rad_s, speed_tau_s
        self.u_m_s = path.command(self, 0.0)[1]  # start already moving

    def step(self, t_s: float, dt_s: float) -> None:
        psi_d, u_d = self.path.command(self, t_s)
        r = HEADING_GAIN_1_S * wrap_angle(psi_d - self.psi_rad)
        r = min(self.r_max, max(-self.r_max, r))
        self.psi_rad = wrap_angle(self.psi_rad + r * dt_s)
        self.u_m_s += dt_s / self.tau * (u_d - self.u_m_s)
        self.x_m += self.u_m_s * math.cos(self.psi_rad) * dt_s
        self.y_m += self.u_m_s * math.sin(self.psi_rad) * dt_s

    def state(self) -> TargetState:
        return TargetState(self.x_m, self.y_m, self.psi_rad, self.u_m_s)


def make_target(t: TargetSettings, rng: np.random.Generator) -> Boat:
    """The target, ``start_distance_m`` ahead of the USV (which starts at the origin, heading east)."""
    check_choice("scenario", t.scenario, SCENARIOS)
    x0, y0 = t.start_distance_m, 0.0
    path = SCENARIO_FACTORIES[t.scenario](t, x0, y0, rng)
    look = BoatLook(t.length_m, t.beam_m, t.freeboard_m, t.cabin_height_m, t.hull_bgr, t.cabin_bgr)
    return Boat(x0, y0, 0.0, path, look, t.turn_rate_max_rad_s, t.speed_tau_s)


_DISTRACTOR_COLOURS = [((40, 40, 40), (200, 200, 200)), ((30, 120, 220), (240, 240, 240)),
                       ((160, 60, 30), (220, 220, 220)), ((235, 235, 235), (60, 160, 60)),
                       ((40, 180, 220), (60, 60, 60))]


def make_distractors(t: TargetSettings, rng: np.random.Generator) -> list[Boat]:
    """Other boats in the forward sector (10-60 m, +-40 deg), straight or circling, random looks."""
    boats = []
    for _ in range(t.distractors):
        rng_m = float(rng.uniform(10.0, 60.0))
        brg = float(rng.uniform(-0.7, 0.7))
        psi = float(rng.uniform(-math.pi, math.pi))
        speed = float(rng.uniform(0.3, 1.5))
        path: Path = Straight(psi, speed) if rng.random() < 0.6 else Circle(float(rng.uniform(6, 20)), speed)
        hull, cabin = _DISTRACTOR_COLOURS[int(rng.integers(len(_DISTRACTOR_COLOURS)))]
        scale = float(rng.uniform(0.8, 2.0))
        look = BoatLook(t.length_m * scale, t.beam_m * scale, t.freeboard_m * scale,
                        t.cabin_height_m * scale, hull, cabin)
        boats.append(Boat(rng_m * math.cos(brg), rng_m * math.sin(brg), psi, path, look, 0.4, 2.0))
    return boats
