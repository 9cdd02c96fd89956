"""Which cluster is the followed boat: the one nearest the guidance fix within a bearing and range gate.

The target's own returns must not push the USV away while it follows at the stand-off, so the
cluster that matches guidance's fix (bearing from the camera, range from the LiDAR gate) is kept
apart and checked only over the target's short horizon (``law``).
"""

from __future__ import annotations

import math

import numpy as np

from usvdash.pipeline.avoidance.decision import TargetFix
from usvdash.pipeline.avoidance.segment import Clusters


def target_cluster(
    clusters: Clusters, fix: TargetFix | None, gate_rad: float, gate_m: float,
    exclude: np.ndarray | None = None,
) -> int | None:
    """Index of the target's cluster, or None (no fix, or nothing inside the gates).

    ``exclude``: clusters that are never the target (another vessel's, with its COLREG rule: one
    meeting us head-on passes within the target's gates).

    A cluster's bearing error is measured to its nearest angular edge (``radius / range`` wide),
    so a long hull seen from close by still matches; among the candidates the smallest normalised
    error (bearing / gate + range / gate) wins.
    """
    if fix is None or clusters.n == 0 or not math.isfinite(fix.bearing_rad):
        return None
    half_width = np.arctan2(clusters.radius_m, np.maximum(clusters.range_m, 1e-6))
    d_bearing = np.abs(np.angle(np.exp(1j * (clusters.bearing_rad - fix.bearing_rad))))
    d_bearing = np.maximum(0.0, d_bearing - half_width)
    cost = d_bearing / gate_rad
    inside = d_bearing <= gate_rad
    if fix.range_m is not None and math.isfinite(fix.range_m):
        d_range = np.maximum(0.0, np.abs(clusters.range_m - fix.range_m) - clusters.radius_m)
        inside &= d_range <= gate_m
        cost = cost + d_range / gate_m
    if exclude is not None:
        inside &= ~exclude
    if not inside.any():
        return None
    cost = np.where(inside, cost, np.inf)
    return int(np.argmin(cost))


PIECE_MAX_M = 1.5
"""A cluster larger than this (half-extent, m) is never a piece of the target (a moored boat is not)."""


def target_parts(clusters: Clusters, j: int, join_m: float) -> np.ndarray:
    """Mask of the clusters that belong to the target's hull with cluster ``j``.

    A hull seen end-on, or through spray, can break into pieces; a small piece (no larger than
    ``PIECE_MAX_M`` or the target's cluster) whose centroid lies within both radii plus
    ``join_m`` of the target's is the target too (never an obstacle, nor a vessel with a rule).
    """
    d = np.hypot(*(clusters.centroid - clusters.centroid[j]).T)
    small = clusters.radius_m <= max(PIECE_MAX_M, float(clusters.radius_m[j]))
    piece = small & (d <= clusters.radius_m + clusters.radius_m[j] + join_m)
    piece[j] = True
    return np.asarray(piece)
