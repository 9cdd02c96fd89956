"""Static obstacles and other vessels: one geometry for the scan, the camera and the truth.

Each obstacle is drawn as still "boats" (``BoatLook.shape``: a buoy post, the boat mesh, a box
per pier segment) and seen by the LiDAR as circles and rectangles of the same size, so the
picture matches the scan. ``vessel_boat`` puts a ``VesselSettings`` on its straight course.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from usvdash.config import BuoyObstacle, MooredObstacle, ObstacleSettings, PolylineObstacle, VesselSettings
from usvdash.sim.scan import rectangle_corners
from usvdash.sim.target import Boat, BoatLook, Straight

BUOY_LOOK = ((30, 90, 235), (30, 30, 200))  # orange-red body, red top mark (BGR)
MOORED_LOOK = ((200, 200, 190), (90, 90, 90))
PIER_BGR = (90, 110, 130)
VESSEL_LOOK = ((60, 60, 60), (210, 210, 210))
MIN_BOX_WIDTH_M = 0.1  # a thin wall is still drawn this wide


@dataclass(frozen=True)
class Obstacle:
    """One configured obstacle: what is drawn (still boats), circles and polygons for the scan."""

    kind: str
    settings: ObstacleSettings
    boats: tuple[Boat, ...]
    circles: tuple[tuple[float, float, float], ...]
    polygons: tuple[np.ndarray, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-able shape for the 3D view and the recording."""
        return {"kind": self.kind, "circles": [list(c) for c in self.circles],
                "polygons": [p.round(3).tolist() for p in self.polygons]}


def _still(x: float, y: float, psi: float, look: BoatLook) -> Boat:
    return Boat(x, y, psi, Straight(psi, 0.0), look, 1.0, 1.0)


def make_obstacle(o: ObstacleSettings) -> Obstacle:
    if isinstance(o, BuoyObstacle):
        d = 2.0 * o.radius_m
        look = BoatLook(d, d, max(0.6, 1.5 * d), 0.3, *BUOY_LOOK, shape="buoy")
        return Obstacle("buoy", o, (_still(o.x_m, o.y_m, 0.0, look),), ((o.x_m, o.y_m, o.radius_m),), ())
    if isinstance(o, MooredObstacle):
        look = BoatLook(o.length_m, o.beam_m, 0.25 * o.beam_m + 0.2, 0.3 * o.beam_m + 0.2, *MOORED_LOOK)
        corners = rectangle_corners(o.x_m, o.y_m, o.psi_rad, o.length_m, o.beam_m)
        return Obstacle("moored", o, (_still(o.x_m, o.y_m, o.psi_rad, look),), (), (corners,))
    assert isinstance(o, PolylineObstacle)
    boats, polys = [], []
    for (ax, ay), (bx, by) in zip(o.points_m, o.points_m[1:], strict=False):
        cx, cy, psi = (ax + bx) / 2, (ay + by) / 2, math.atan2(by - ay, bx - ax)
        length = math.hypot(bx - ax, by - ay)
        look = BoatLook(length, max(o.width_m, MIN_BOX_WIDTH_M), o.height_m, 0.0, PIER_BGR, PIER_BGR, shape="box")
        boats.append(_still(cx, cy, psi, look))
        polys.append(rectangle_corners(cx, cy, psi, length, o.width_m))
    return Obstacle("polyline", o, tuple(boats), (), tuple(polys))


def vessel_boat(v: VesselSettings) -> Boat:
    """A vessel on its straight course at its speed from the start."""
    look = BoatLook(v.length_m, v.beam_m, 0.25 * v.beam_m + 0.2, 0.35 * v.beam_m + 0.2, *VESSEL_LOOK)
    return Boat(v.x_m, v.y_m, v.psi_rad, Straight(v.psi_rad, v.speed_m_s), look, 0.4, 2.0)


def hull_corners(boat: Boat) -> np.ndarray:
    """A boat's hull rectangle (length x beam) in the world, ``(4, 2)``."""
    return rectangle_corners(boat.x_m, boat.y_m, boat.psi_rad, boat.look.length_m, boat.look.beam_m)
