"""Hull-to-hull clearance between convex polygons and circles (truth for trials and tests).

Two convex polygons overlap when no edge normal of either separates them (separating axis
theorem); then the clearance is 0, else it is the smallest vertex-to-edge distance either way.
A circle's clearance is the polygon's distance to its centre (0 inside) minus its radius.
Plain floats: for 4-corner hulls this is ~4x faster than NumPy on such tiny arrays, and the
trial runner calls it for every object every control step.
"""

from __future__ import annotations

import math

import numpy as np

Poly = list[tuple[float, float]]


def _points(poly: np.ndarray | Poly) -> Poly:
    return [(float(x), float(y)) for x, y in (poly.tolist() if isinstance(poly, np.ndarray) else poly)]


def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    s = ((px - ax) * ex + (py - ay) * ey) / ee if ee > 1e-18 else 0.0
    s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    return math.hypot(px - ax - s * ex, py - ay - s * ey)


def _point_polygon(px: float, py: float, q: Poly) -> float:
    m = len(q)
    return min(_point_segment(px, py, *q[j], *q[(j + 1) % m]) for j in range(m))


def _separated(a: Poly, b: Poly) -> bool:
    for poly in (a, b):
        n = len(poly)
        for i in range(n):
            (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
            nx, ny = y0 - y1, x1 - x0
            pa = [x * nx + y * ny for x, y in a]
            pb = [x * nx + y * ny for x, y in b]
            if max(pa) < min(pb) or max(pb) < min(pa):
                return True
    return False


def _inside(px: float, py: float, poly: Poly) -> bool:
    n, sign = len(poly), 0
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        c = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)
        if c != 0:
            if sign and (c > 0) != (sign > 0):
                return False
            sign = 1 if c > 0 else -1
    return True


def rectangle(x_m: float, y_m: float, psi_rad: float, length_m: float, beam_m: float) -> Poly:
    """The corners of a rectangle centred at ``(x, y)``, long axis along ``psi`` (like
    ``scan.rectangle_corners``, as floats)."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    hl, hb = length_m / 2.0, beam_m / 2.0
    return [(x_m + c * u - s * v, y_m + s * u + c * v) for u, v in ((hl, hb), (-hl, hb), (-hl, -hb), (hl, -hb))]


def polygon_clearance(a: np.ndarray | Poly, b: np.ndarray | Poly) -> float:
    """Gap between two convex polygons (m); 0 when they touch or overlap."""
    pa, pb = _points(a), _points(b)
    if not _separated(pa, pb):
        return 0.0
    return min(min(_point_polygon(x, y, pb) for x, y in pa), min(_point_polygon(x, y, pa) for x, y in pb))


def circle_clearance(poly: np.ndarray | Poly, cx: float, cy: float, r: float) -> float:
    """Gap between a convex polygon and a circle (m); 0 when they touch or overlap."""
    p = _points(poly)
    if _inside(cx, cy, p):
        return 0.0
    return max(0.0, _point_polygon(cx, cy, p) - r)
