"""Planar LiDAR sweep by vectorised ray casting against circles and line segments.

Every shape is a circle (buoys) or a set of segments (hull rectangles of boats, moored or under
way; boxes of piers; thin walls). A beam from the sensor ``o`` along ``d`` hits

- a circle (centre ``c``, radius ``r``) at ``t = b - sqrt(b^2 - |c - o|^2 + r^2)``, ``b = d . (c - o)``;
- a segment ``p + s e`` (``0 <= s <= 1``) at ``t = (p - o) x e / (d x e)``, ``s = (p - o) x d / (d x e)``;

and returns the smallest ``t > 0`` over all shapes, so a nearer shape hides a farther one. Then
Gaussian range noise, per-beam dropouts on what was hit, spray clutter (spurious returns close to
the hull, only with spray: ``spray_level`` > 0), and NaN outside ``[range_min_m, range_max_m]``.
Each sweep draws the same number of random numbers whatever it sees, so a seed gives one scan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvdash.config import LidarSettings
from usvdash.types import LaserScan


@dataclass(frozen=True)
class Shapes:
    """World-frame geometry the beams can hit: circles ``(n, 3)`` ``(cx, cy, r)`` and segments
    ``(m, 4)`` ``(px, py, qx, qy)``, metres."""

    circles: np.ndarray
    segments: np.ndarray

    @classmethod
    def build(cls, circles: list[tuple[float, float, float]], segments: list[np.ndarray]) -> Shapes:
        c = np.asarray(circles, np.float64).reshape(-1, 3)
        s = np.vstack(segments) if segments else np.empty((0, 4))
        return cls(c, s)


def rectangle_corners(x_m: float, y_m: float, psi_rad: float, length_m: float, beam_m: float) -> np.ndarray:
    """The 4 world corners ``(4, 2)`` of a rectangle centred at ``(x, y)``, long axis along ``psi``."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    hl, hb = length_m / 2.0, beam_m / 2.0
    local = np.array([(hl, hb), (-hl, hb), (-hl, -hb), (hl, -hb)])
    return np.column_stack((x_m + c * local[:, 0] - s * local[:, 1], y_m + s * local[:, 0] + c * local[:, 1]))


def polygon_segments(corners: np.ndarray) -> np.ndarray:
    """The closed polygon's edges as ``(n, 4)`` segments."""
    return np.hstack((corners, np.roll(corners, -1, axis=0)))


def cast(ox: float, oy: float, angles_w: np.ndarray, shapes: Shapes, range_max_m: float) -> np.ndarray:
    """Distance along each world-frame beam angle to the nearest shape (inf: nothing in range)."""
    dx, dy = np.cos(angles_w), np.sin(angles_w)
    best = np.full(angles_w.shape, np.inf)
    circ = shapes.circles
    if len(circ):
        cx, cy, r = circ[:, 0] - ox, circ[:, 1] - oy, circ[:, 2]
        near = np.hypot(cx, cy) - r <= range_max_m
        cx, cy, r = cx[near], cy[near], r[near]
        if len(cx):
            b = dx[:, None] * cx[None, :] + dy[:, None] * cy[None, :]
            disc = b * b - (cx * cx + cy * cy - r * r)[None, :]
            root = np.sqrt(np.maximum(disc, 0.0))
            t0, t1 = b - root, b + root
            t = np.where(t0 > 0, t0, t1)  # inside a circle: its far side
            t = np.where((disc >= 0) & (t > 0), t, np.inf)
            best = np.minimum(best, t.min(axis=1))
    seg = shapes.segments
    if len(seg):
        px, py = seg[:, 0] - ox, seg[:, 1] - oy
        ex, ey = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
        # Segments wholly beyond the range cannot be hit (distance to the nearer end minus nothing:
        # a cheap bound is the distance to the segment's midpoint minus half its length).
        near = np.hypot(px + 0.5 * ex, py + 0.5 * ey) - 0.5 * np.hypot(ex, ey) <= range_max_m
        px, py, ex, ey = px[near], py[near], ex[near], ey[near]
        if len(px):
            den = dx[:, None] * ey[None, :] - dy[:, None] * ex[None, :]
            ok = np.abs(den) > 1e-12
            inv = np.where(ok, 1.0 / np.where(ok, den, 1.0), 0.0)
            t = (px * ey - py * ex)[None, :] * inv
            s = (px[None, :] * dy[:, None] - py[None, :] * dx[:, None]) * inv
            hit = ok & (t > 0) & (s >= 0.0) & (s <= 1.0)
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=1))
    return best


class Scanner:
    """One planar LiDAR (``sim.lidar``): beam layout, noise, dropouts and spray clutter.

    Beams span ``fov_deg`` centred on the bow, edges included (``beams - 1`` steps; a full
    circle has ``beams`` steps so no two beams coincide).
    """

    def __init__(self, s: LidarSettings, rng: np.random.Generator) -> None:
        self.s, self.rng = s, rng
        fov = math.radians(s.fov_deg)
        full = s.fov_deg >= 360.0
        self.angle_step_rad = fov / (s.beams if full else s.beams - 1)
        self.angle_min_rad = -math.pi if full else -fov / 2.0
        self.angles_body = self.angle_min_rad + self.angle_step_rad * np.arange(s.beams)

    def sweep(self, x_m: float, y_m: float, psi_rad: float, t_s: float, shapes: Shapes,
              spray_level: float = 0.0) -> LaserScan:
        """The scan from a sensor at ``(x, y)`` heading ``psi``; ``spray_level`` 0 = no clutter."""
        s, rng, n = self.s, self.rng, self.s.beams
        true = cast(x_m, y_m, psi_rad + self.angles_body, shapes, s.range_max_m)
        noise = rng.standard_normal(n)
        drop = rng.random(n) < s.scan_dropout_prob
        clutter_n = int(rng.poisson(s.spray_clutter_per_sweep * max(0.0, spray_level)))
        clutter_n = min(clutter_n, n)
        clutter_beams = rng.integers(0, n, clutter_n)
        clutter_r = rng.uniform(s.range_min_m, max(s.range_min_m, s.spray_range_m), clutter_n)
        r = true + s.noise_m * noise
        r[drop] = np.inf
        if clutter_n:
            np.minimum.at(r, clutter_beams, clutter_r)
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(r) | (r < s.range_min_m) | (r > s.range_max_m)
        r[bad] = np.nan
        return LaserScan(t_s, self.angle_min_rad, self.angle_step_rad, r.astype(np.float32),
                         s.range_min_m, s.range_max_m)
