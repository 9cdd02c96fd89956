"""Hand-made worlds for the avoidance tests: circles and walls, ray-cast into a ``LaserScan``.

Positions are world-frame (x east, y north); a scan is cast from the USV's pose like a planar
LiDAR: 720 beams over the full circle, NaN beyond ``range_max_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usvdash.types import LaserScan, NavState


@dataclass
class Circle:
    x_m: float
    y_m: float
    radius_m: float
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0


@dataclass
class Wall:
    x0_m: float
    y0_m: float
    x1_m: float
    y1_m: float


@dataclass
class World:
    circles: list[Circle] = field(default_factory=list)
    walls: list[Wall] = field(default_factory=list)
    n_beams: int = 720
    range_max_m: float = 30.0

    def step(self, dt_s: float) -> None:
        for c in self.circles:
            c.x_m += c.vx_m_s * dt_s
            c.y_m += c.vy_m_s * dt_s

    def scan(self, x_m: float, y_m: float, psi_rad: float, t_s: float = 0.0) -> LaserScan:
        step = 2.0 * math.pi / self.n_beams
        a_body = -math.pi + step * np.arange(self.n_beams)
        a = a_body + psi_rad
        dx, dy = np.cos(a), np.sin(a)
        best = np.full(self.n_beams, np.inf)
        for c in self.circles:  # |o + t d - c| = r
            ox, oy = x_m - c.x_m, y_m - c.y_m
            b = ox * dx + oy * dy
            disc = b * b - (ox * ox + oy * oy - c.radius_m**2)
            t = -b - np.sqrt(np.maximum(disc, 0.0))
            best = np.where((disc >= 0) & (t > 0) & (t < best), t, best)
        for w in self.walls:
            ex, ey = w.x1_m - w.x0_m, w.y1_m - w.y0_m
            den = dx * ey - dy * ex
            with np.errstate(divide="ignore", invalid="ignore"):
                t = ((w.x0_m - x_m) * ey - (w.y0_m - y_m) * ex) / den
                s = ((w.x0_m - x_m) * dy - (w.y0_m - y_m) * dx) / den
            hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1) & (t < best)
            best = np.where(hit, t, best)
        ranges = np.where(best <= self.range_max_m, best, np.nan).astype(np.float32)
        return LaserScan(t_s, -math.pi, step, ranges, 0.05, self.range_max_m)

    def nav(self, x_m: float, y_m: float, psi_rad: float, u_m_s: float, t_s: float = 0.0) -> NavState:
        return NavState(t_s=t_s, psi_rad=psi_rad, u_m_s=u_m_s, x_m=x_m, y_m=y_m,
                        scan=self.scan(x_m, y_m, psi_rad, t_s))

    def min_clearance_m(self, x_m: float, y_m: float) -> float:
        """Centre-to-surface distance from a point to the nearest body (for roll-out checks)."""
        d = math.inf
        for c in self.circles:
            d = min(d, math.hypot(x_m - c.x_m, y_m - c.y_m) - c.radius_m)
        for w in self.walls:
            ex, ey = w.x1_m - w.x0_m, w.y1_m - w.y0_m
            s = max(0.0, min(1.0, ((x_m - w.x0_m) * ex + (y_m - w.y0_m) * ey) / (ex * ex + ey * ey)))
            d = min(d, math.hypot(x_m - w.x0_m - s * ex, y_m - w.y0_m - s * ey))
        return d


@dataclass
class Boat:
    """A kinematic USV for roll-outs: speed lag ``tau_s``, turn rate at most ``r_max_rad_s``."""

    x_m: float = 0.0
    y_m: float = 0.0
    psi_rad: float = 0.0
    u_m_s: float = 0.0
    tau_s: float = 0.5
    r_max_rad_s: float = 1.0

    def step(self, psi_d: float, u_d: float, dt_s: float) -> None:
        err = math.remainder(psi_d - self.psi_rad, 2 * math.pi)
        self.psi_rad += max(-self.r_max_rad_s * dt_s, min(self.r_max_rad_s * dt_s, err))
        self.u_m_s += (u_d - self.u_m_s) * dt_s / self.tau_s
        self.x_m += self.u_m_s * math.cos(self.psi_rad) * dt_s
        self.y_m += self.u_m_s * math.sin(self.psi_rad) * dt_s
