"""Multi-object tracking of scan clusters: a constant-velocity Kalman filter per track (filterpy).

Each scan's cluster centroids are put in the world frame (``to_world``), predicted tracks are
matched to them by ``scipy.optimize.linear_sum_assignment`` on the squared Mahalanobis distance
``d^2 = y' S^-1 y`` (``y`` the innovation, ``S = H P H' + R``), pairs above the chi-square gate are
refused, a new cluster starts a tentative track, which is confirmed after ``birth_hits`` hits in
its first ``birth_window`` scans and dropped otherwise; a track dies after ``max_misses`` scans
without a hit. State ``[x, vx, y, vy]``, white-acceleration process noise (``q`` m/s^2).
A track is ``moving`` when its speed estimate exceeds ``moving_speed_m_s`` and its cluster is small
enough to be a vessel (a pier seen from a moving boat changes shape, it does not sail).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

VESSEL_MIN_RADIUS_M = 0.15
"""A cluster smaller than this (one or two returns: spray, a wave crest) is never a vessel."""

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])


def cv_filter(xy: tuple[float, float], meas_sigma_m: float, speed_sigma_m_s: float) -> KalmanFilter:
    """A constant-velocity filter ``[x, vx, y, vy]`` started at ``xy``, at rest within ``speed_sigma_m_s``."""
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.x = np.array([[xy[0]], [0.0], [xy[1]], [0.0]])
    kf.H = _H.copy()
    kf.R = np.eye(2) * meas_sigma_m**2
    kf.P = np.diag([meas_sigma_m**2, speed_sigma_m_s**2] * 2)
    return kf


def cv_predict(kf: KalmanFilter, dt_s: float, accel_sigma_m_s2: float) -> None:
    """``kf`` (from ``cv_filter``) moved on ``dt_s`` seconds (white-noise acceleration)."""
    if dt_s <= 0:
        return
    kf.F = np.array([[1.0, dt_s, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, dt_s], [0, 0, 0, 1.0]])
    kf.Q = Q_discrete_white_noise(dim=2, dt=dt_s, var=accel_sigma_m_s2**2, block_size=2)
    kf.predict()


@dataclass(frozen=True)
class TrackerParams:
    gate_chi2: float = 9.21
    birth_hits: int = 3
    birth_window: int = 5
    max_misses: int = 10
    moving_speed_m_s: float = 0.15
    vessel_max_radius_m: float = 4.0
    meas_sigma_m: float = 0.3
    accel_sigma_m_s2: float = 1.0
    init_speed_sigma_m_s: float = 2.0

    def __post_init__(self) -> None:
        if self.birth_hits > self.birth_window:
            raise ValueError(
                f"TrackerParams.birth_hits ({self.birth_hits}) must be <= birth_window ({self.birth_window})")


@dataclass
class Track:
    """One object followed over scans (mutable: the tracker owns it)."""

    track_id: int
    kf: KalmanFilter
    radius_m: float
    age: int = 1
    hits: int = 1
    misses: int = 0
    confirmed: bool = False
    cluster: int | None = None
    """The index of this scan's cluster that updated it (None: missed this scan)."""
    history: list[bool] = field(default_factory=lambda: [True])
    born_t_s: float = 0.0

    @property
    def xy(self) -> tuple[float, float]:
        return float(self.kf.x[0, 0]), float(self.kf.x[2, 0])

    @property
    def v(self) -> tuple[float, float]:
        return float(self.kf.x[1, 0]), float(self.kf.x[3, 0])

    def speed_m_s(self) -> float:
        return math.hypot(*self.v)


def to_world(points_body: np.ndarray, x_m: float, y_m: float, psi_rad: float) -> np.ndarray:
    """Body-frame points ``(n, 2)`` (x forward, y left) -> world frame, USV at ``(x, y)`` heading ``psi``."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    out = np.empty_like(points_body, dtype=np.float64)
    out[:, 0] = x_m + c * points_body[:, 0] - s * points_body[:, 1]
    out[:, 1] = y_m + s * points_body[:, 0] + c * points_body[:, 1]
    return out


class ObstacleTracker:
    """Tracks of cluster centroids in the world frame; ``step`` once per scan."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self.reset()

    def reset(self) -> None:
        self.tracks: list[Track] = []
        self._next_id = 1
        self._t_s: float | None = None

    def confirmed(self) -> list[Track]:
        return [t for t in self.tracks if t.confirmed]

    def is_moving(self, track: Track) -> bool:
        """Confirmed, the size of a vessel, and faster than ``moving_speed_m_s`` by one sigma."""
        p = self.params
        if not (track.confirmed and track.hits >= p.birth_hits + 2
                and VESSEL_MIN_RADIUS_M <= track.radius_m <= p.vessel_max_radius_m):
            return False
        sigma = math.sqrt(max(0.0, (track.kf.P[1, 1] + track.kf.P[3, 3]) / 2.0))
        return track.speed_m_s() > p.moving_speed_m_s + sigma

    def step(self, t_s: float, centroids_world: np.ndarray, radii_m: np.ndarray) -> None:
        """Predict to ``t_s``, associate the ``(n, 2)`` centroids, update, give birth, bury."""
        dt = 0.0 if self._t_s is None else max(0.0, t_s - self._t_s)
        self._t_s = t_s
        for tr in self.tracks:
            self._predict(tr, dt)
            tr.cluster = None
        n_tr, n_cl = len(self.tracks), centroids_world.shape[0]
        used = np.zeros(n_cl, bool)
        if n_tr and n_cl:
            cost = np.full((n_tr, n_cl), 1e6)
            for i, tr in enumerate(self.tracks):
                s = _H @ tr.kf.P @ _H.T + tr.kf.R
                y = centroids_world - np.array(tr.xy)
                d2 = np.einsum("ni,ij,nj->n", y, np.linalg.inv(s), y)
                # a large object's centroid wanders as more of it comes into view: widen by its size
                near = np.hypot(y[:, 0], y[:, 1]) <= 0.5 * np.maximum(tr.radius_m, radii_m)
                cost[i] = np.where((d2 <= self.params.gate_chi2) | near, d2, 1e6)
            rows, cols = linear_sum_assignment(cost)
            for i, j in zip(rows.tolist(), cols.tolist(), strict=True):
                if cost[i, j] >= 1e6:
                    continue
                tr = self.tracks[i]
                tr.kf.update(centroids_world[j].reshape(2, 1))
                tr.radius_m = 0.7 * tr.radius_m + 0.3 * float(radii_m[j])
                tr.cluster = int(j)
                used[j] = True
        alive: list[Track] = []
        p = self.params
        for tr in self.tracks:
            hit = tr.cluster is not None
            tr.age += 1
            tr.history = (tr.history + [hit])[-p.birth_window:]
            if hit:
                tr.hits += 1
                tr.misses = 0
            else:
                tr.misses += 1
            if not tr.confirmed:
                if sum(tr.history) >= p.birth_hits:
                    tr.confirmed = True
                elif tr.age >= p.birth_window:
                    continue  # M of N failed: a flicker, not an object
            if tr.misses > p.max_misses:
                continue
            alive.append(tr)
        for j in np.flatnonzero(~used).tolist():
            alive.append(self._birth(centroids_world[j], float(radii_m[j]), int(j), t_s))
        self.tracks = alive

    def _predict(self, tr: Track, dt: float) -> None:
        cv_predict(tr.kf, dt, self.params.accel_sigma_m_s2)

    def _birth(self, xy: np.ndarray, radius_m: float, cluster: int, t_s: float) -> Track:
        p = self.params
        kf = cv_filter((float(xy[0]), float(xy[1])), p.meas_sigma_m, p.init_speed_sigma_m_s)
        tr = Track(self._next_id, kf, radius_m, cluster=cluster, born_t_s=t_s)
        self._next_id += 1
        if self.params.birth_hits <= 1:
            tr.confirmed = True
        return tr
