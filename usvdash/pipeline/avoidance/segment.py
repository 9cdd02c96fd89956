"""A scan -> clusters: adjacent-beam breakpoint segmentation with an adaptive threshold.

Two neighbouring returns belong to one object when the gap between them is at most
``gap_m + ratio * min(r_i, r_{i+1})`` (the spacing of beams grows with range, so a fixed
threshold would split far objects and merge near ones); more than ``max_skip`` beams in a row
without a return end a cluster (a dropout or two on one hull does not split it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usvdash.types import LaserScan


@dataclass(frozen=True, eq=False)
class Clusters:
    """Clusters of one scan, body frame (x forward, y left), as parallel arrays of length ``n``.

    ``points`` is ``(m, 2)`` for every valid return and ``label[i]`` its cluster; ``centroid``
    ``(n, 2)``, ``radius_m`` (half the extent: farthest point from the centroid), ``nearest_m``
    (range of the closest point), ``bearing_rad`` of the centroid, ``range_m`` of the centroid.
    """

    points: np.ndarray
    label: np.ndarray
    centroid: np.ndarray
    radius_m: np.ndarray
    nearest_m: np.ndarray
    bearing_rad: np.ndarray
    range_m: np.ndarray

    @property
    def n(self) -> int:
        return int(self.centroid.shape[0])


def segment(scan: LaserScan, gap_m: float = 0.5, ratio: float = 0.05, max_skip: int = 3,
            min_points: int = 3, min_size_m: float = 0.3) -> Clusters:
    """Split ``scan`` into clusters (vectorised: one pass of numpy, no Python loop per beam).

    Up to ``max_skip`` beams without a return inside an object (dropouts on a wet hull) do not
    split it; the distance between the returns either side still must pass the threshold.
    Clutter is dropped: a cluster with fewer than ``min(min_points, n_expected)`` returns, where
    an object ``min_size_m`` across at its range would give ``n_expected`` beams (spray a metre
    off the hull is one return where a real object gives dozens; far away one return is enough).
    """
    ranges = scan.ranges_m.astype(np.float64)
    idx = np.flatnonzero(scan.valid())
    a = scan.angles_rad()[idx]
    r = ranges[idx]
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    for _ in range(2):  # label, drop clutter, label again (spray inside a hull no longer splits it)
        if idx.shape[0] == 0:
            empty = np.zeros(0)
            return Clusters(pts, np.zeros(0, np.int64), np.zeros((0, 2)), empty, empty, empty, empty)
        label = _labels(scan, idx, pts, r, gap_m, ratio, max_skip)
        n = int(label.max()) + 1
        count = np.bincount(label, minlength=n).astype(np.float64)
        near0 = np.full(n, np.inf)
        np.minimum.at(near0, label, r)
        expected = np.floor(min_size_m / (np.maximum(near0, 1e-3) * scan.angle_step_rad))
        real = count >= np.minimum(min_points, np.maximum(1.0, expected))
        if real.all():
            break
        keep = real[label]
        idx, r, pts = idx[keep], r[keep], pts[keep]
    sums = np.column_stack((np.bincount(label, pts[:, 0], n), np.bincount(label, pts[:, 1], n)))
    centroid: np.ndarray = sums.astype(np.float64) / count[:, None]
    dist = np.linalg.norm(pts - centroid[label], axis=1)
    radius = np.zeros(n)
    np.maximum.at(radius, label, dist)
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, label, r)
    return Clusters(
        points=pts, label=label, centroid=centroid, radius_m=radius, nearest_m=nearest,
        bearing_rad=np.arctan2(centroid[:, 1], centroid[:, 0]), range_m=np.hypot(centroid[:, 0], centroid[:, 1]),
    )


def _labels(scan: LaserScan, idx: np.ndarray, pts: np.ndarray, r: np.ndarray, gap_m: float, ratio: float,
            max_skip: int) -> np.ndarray:
    """Cluster label per return: a new cluster where the breakpoint test fails."""
    skip = np.diff(idx)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    threshold = gap_m + ratio * np.minimum(r[:-1], r[1:])
    new = (skip > max_skip + 1) | (step > threshold * np.maximum(1, skip))
    label = np.concatenate(([0], np.cumsum(new)))
    m = idx.shape[0]
    if _wraps(scan) and m > 1 and idx[0] + scan.n_beams - idx[-1] <= max_skip + 1:
        gap = float(np.linalg.norm(pts[0] - pts[-1]))
        if gap <= gap_m + ratio * min(r[0], r[-1]) and label[-1] != 0:
            label[label == label[-1]] = 0  # a full circle: the last cluster continues the first
            label = np.unique(label, return_inverse=True)[1]
    return np.asarray(label)


def _wraps(scan: LaserScan) -> bool:
    """The beams cover the full circle (the last neighbours the first)."""
    return bool(scan.n_beams * scan.angle_step_rad >= 2.0 * np.pi - 1e-6)
