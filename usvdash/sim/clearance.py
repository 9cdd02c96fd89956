"""Hull-to-hull clearance between convex polygons and circles (truth for trials and tests).

Two convex polygons overlap when no edge normal of either separates them (separating axis
theorem); then the clearance is 0, else it is the smallest vertex-to-edge distance either way.
A circle's clearance is the polygon's distance to its centre (0 inside) minus its radius.
"""

from __future__ import annotations

import numpy as np


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack((-edges[:, 1], edges[:, 0]))
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(axis=0) < pb.min(axis=0)) | (pb.max(axis=0) < pa.min(axis=0))):
            return False
    return True


def point_polygon_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point ``(n, 2)`` to the edges of ``poly`` ``(m, 2)`` (not 0 inside)."""
    p, q = poly, np.roll(poly, -1, axis=0)
    e = q - p
    ee = np.maximum((e * e).sum(axis=1), 1e-18)
    rel = points[:, None, :] - p[None, :, :]
    s = np.clip((rel * e[None]).sum(axis=2) / ee[None], 0.0, 1.0)
    d = rel - s[..., None] * e[None]
    return np.sqrt((d * d).sum(axis=2)).min(axis=1)


def _inside(point: np.ndarray, poly: np.ndarray) -> bool:
    e = np.roll(poly, -1, axis=0) - poly
    rel = point[None, :] - poly
    cross = e[:, 0] * rel[:, 1] - e[:, 1] * rel[:, 0]
    return bool(np.all(cross >= 0) or np.all(cross <= 0))


def polygon_clearance(a: np.ndarray, b: np.ndarray) -> float:
    """Gap between two convex polygons (m); 0 when they touch or overlap."""
    if _overlap(a, b):
        return 0.0
    return float(min(point_polygon_distance(a, b).min(), point_polygon_distance(b, a).min()))


def circle_clearance(poly: np.ndarray, cx: float, cy: float, r: float) -> float:
    """Gap between a convex polygon and a circle (m); 0 when they touch or overlap."""
    c = np.array([cx, cy])
    if _inside(c, poly):
        return 0.0
    return max(0.0, float(point_polygon_distance(c[None], poly)[0]) - r)
