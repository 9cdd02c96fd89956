"""The detour: a planned way round what stands between us and the target (docs/avoidance.md).

The velocity-obstacle law (``law``) looks ``horizon_s`` ahead along straight candidates: with a
pier between us and the target it finds no way forward that keeps the target in view, and waits
in the corner the pier makes; in front of a buoy or two moored hulls it can stall with the target
in view while the target runs away. Here every return of the sweep goes on a grid (``cell_m``)
round us and the target; each cell costs by its distance to the nearest return
(``cv2.distanceTransform``): ``blocked_cost`` inside ``reach_m`` (our radius plus the clearance),
rising from 1 over the margin beyond it. Dijkstra (``scipy.sparse.csgraph``) from our cell gives
the cheapest path to the cells within ``goal_radius_m`` of the target, and the follow heading
becomes the bearing of the path ``lookahead_m`` along. Unseen space counts as free (a route behind
the pier is tried, and given up as the scan shows it closed). ``DetourPlanner`` keeps the way from
sweep to sweep; ``TargetPlace`` says where the target is while no sensor sees it.

The law still keeps the clearance: the detour only changes where it is asked to go.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from usvdash.pipeline.avoidance.tracks import cv_filter, cv_predict


@dataclass(frozen=True)
class DetourParams:
    """How the detour is planned (metres)."""

    reach_m: float = 2.85
    """Our radius plus the clearance: a path cell closer than this to a return is (nearly) barred."""
    margin_m: float = 1.5
    """Beyond ``reach_m``, a cell this much closer costs up to ``1 + margin_cost`` per metre."""
    cell_m: float = 0.5
    pad_m: float = 12.0
    """The grid spans us and the target plus this on every side."""
    max_span_m: float = 90.0
    """...and at most this wide and high (a far target: the grid ends this side of it)."""
    goal_radius_m: float = 4.0
    """Reaching within this of the target is reaching it (the stand-off stops us well short); more
    than ``reach_m``, since the target's own returns are on the grid (a hull moored beside it may
    be in the same cluster)."""
    lookahead_m: float = 4.0
    margin_cost: float = 4.0
    blocked_cost: float = 200.0
    keep_factor: float = 0.6
    """Cells within a cell of the previous sweep's path cost this much of their cost: the way round
    stays on the side it took (two hulls either side of a gap are two equal ways)."""
    detour_m: float = 1.0
    """A path longer than the straight line by more than this is a detour."""


@dataclass(frozen=True)
class Detour:
    """A planned way to the target: the world heading to steer now and the path's length and shape."""

    heading_rad: float
    length_m: float
    direct_m: float
    path_xy: np.ndarray
    """(k, 2) path points relative to us, world axes, from us to the target's side."""


def line_blocked(static_xy: np.ndarray, goal_xy: tuple[float, float], reach_m: float, short_of_m: float) -> bool:
    """Whether a return lies within ``reach_m`` of the straight way to ``goal_xy``, up to
    ``short_of_m`` before it (returns next to the target itself do not block following it)."""
    gx, gy = goal_xy
    length = math.hypot(gx, gy)
    end = length - short_of_m
    if static_xy.shape[0] == 0 or end <= 0:
        return False
    ux, uy = gx / length, gy / length
    along = static_xy[:, 0] * ux + static_xy[:, 1] * uy
    across = np.abs(static_xy[:, 1] * ux - static_xy[:, 0] * uy)
    t = np.clip(along, 0.0, end)
    dist2 = (along - t) ** 2 + across**2
    return bool((dist2 < reach_m * reach_m).any())


def plan(
    static_xy: np.ndarray, goal_xy: tuple[float, float], params: DetourParams | None = None,
    previous_xy: np.ndarray | None = None,
) -> Detour | None:
    """The cheapest way from us (the origin) to within ``goal_radius_m`` of ``goal_xy`` round
    ``static_xy`` (relative to us, world axes); None when it is no longer than the straight way
    by ``detour_m`` (nothing to go round), or when every way passes closer than ``reach_m`` to a
    return (no way round: the law stops short). ``previous_xy``: the last path (relative to us
    now), preferred by ``keep_factor``."""
    p = params or DetourParams()
    gx, gy = goal_xy
    half = 0.5 * p.max_span_m
    lo = np.array([max(min(0.0, gx) - p.pad_m, -half), max(min(0.0, gy) - p.pad_m, -half)])
    hi = np.array([min(max(0.0, gx) + p.pad_m, half), min(max(0.0, gy) + p.pad_m, half)])
    cols, rows = (int(v) for v in np.ceil((hi - lo) / p.cell_m))
    if cols < 2 or rows < 2:
        return None
    free = np.full((rows, cols), 255, np.uint8)
    cells = np.floor((static_xy - lo) / p.cell_m).astype(np.int64) if static_xy.shape[0] else np.zeros((0, 2), int)
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < cols) & (cells[:, 1] >= 0) & (cells[:, 1] < rows)
    free[cells[inside, 1], cells[inside, 0]] = 0
    dist_m = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * p.cell_m
    cost = 1.0 + p.margin_cost * np.clip((p.reach_m + p.margin_m - dist_m) / p.margin_m, 0.0, 1.0)
    cost[dist_m < p.reach_m] = p.blocked_cost
    if previous_xy is not None and previous_xy.shape[0]:
        near = np.zeros((rows, cols), np.uint8)
        prev = np.floor((previous_xy - lo) / p.cell_m).astype(np.int32)
        cv2.polylines(near, [prev.reshape(-1, 1, 2)], False, 1, thickness=3)
        free_cells = (near > 0) & (cost < p.blocked_cost)
        cost[free_cells] *= p.keep_factor
    start = _cell(np.zeros(2), lo, p.cell_m, cols, rows)
    dist, pred, _ = dijkstra(_grid_graph(cost.ravel(), rows, cols, p.cell_m), directed=False,
                             indices=np.array([start]), return_predecessors=True, min_only=True)
    centres_x = lo[0] + (np.arange(cols) + 0.5) * p.cell_m
    centres_y = lo[1] + (np.arange(rows) + 0.5) * p.cell_m
    near_goal = np.hypot(centres_x[None, :] - gx, centres_y[:, None] - gy) <= p.goal_radius_m
    if not near_goal.any():  # the target beyond the grid: head for its edge nearest the target
        edge = np.zeros((rows, cols), bool)
        edge[[0, -1], :] = edge[:, [0, -1]] = True
        to_goal = np.hypot(centres_x[None, :] - gx, centres_y[:, None] - gy)
        near_goal = edge & (to_goal <= to_goal[edge].min() + p.goal_radius_m)
    goals = np.flatnonzero(near_goal.ravel())
    goal = int(goals[np.argmin(dist[goals])])
    if not math.isfinite(dist[goal]):
        return None
    path = [goal]
    while path[-1] != start:
        path.append(int(pred[path[-1]]))
    idx = np.array(path[::-1])
    barred = cost.ravel()[idx] >= p.blocked_cost
    leaving = int(np.argmin(barred)) if not barred.all() else len(idx)  # we may start inside the reach
    if barred[leaving:].any():  # no way round keeps the clearance: nothing to plan (the law waits)
        return None
    xy = np.column_stack((centres_x[idx % cols], centres_y[idx // cols]))
    xy[0] = 0.0
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    if length <= math.hypot(float(xy[-1, 0]), float(xy[-1, 1])) + p.detour_m:  # as good as straight there
        return None
    direct = max(0.0, math.hypot(gx, gy) - p.goal_radius_m)
    along = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    ahead = xy[min(int(np.searchsorted(along, p.lookahead_m)), len(xy) - 1)]
    return Detour(math.atan2(float(ahead[1]), float(ahead[0])), length, direct, xy)


def _cell(xy: np.ndarray, lo: np.ndarray, cell_m: float, cols: int, rows: int) -> int:
    c = min(max(int((xy[0] - lo[0]) // cell_m), 0), cols - 1)
    r = min(max(int((xy[1] - lo[1]) // cell_m), 0), rows - 1)
    return r * cols + c


def _grid_graph(cost: np.ndarray, rows: int, cols: int, cell_m: float) -> csr_matrix:
    """8-connected grid; an edge costs its length times the mean of its two cells' costs."""
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):  # each undirected edge once
        a = idx[0:rows - dr, max(0, -dc):cols - max(0, dc)]
        b = idx[dr:rows, max(0, dc):cols - max(0, -dc)]
        a, b = a.ravel(), b.ravel()
        src.append(a)
        dst.append(b)
        w.append(cell_m * math.hypot(dr, dc) * 0.5 * (cost[a] + cost[b]))
    n = rows * cols
    return csr_matrix((np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(n, n))


class TargetPlace:
    """Where the followed boat is in the tracks' frame: the obstacle tracker's constant-velocity
    Kalman filter (``tracks.cv_filter``) on its camera and range fixes, predicted for at most
    ``predict_s`` after the last one.

    Guidance's own prediction is a bearing and a range from us, and our own detour bends it (it
    drifted 40 deg in 3 s round the pier); the LiDAR track's velocity is no better (a hull the
    target passes close by shares its cluster and slows its track); differencing the fixes gave
    1 m/s of error for each metre a fix jumped (the range sensor's and the camera's differ).
    """

    def __init__(self, predict_s: float = 10.0, fix_sigma_m: float = 0.5, accel_sigma_m_s2: float = 0.3,
                 speed_sigma_m_s: float = 2.0) -> None:
        self.predict_s = predict_s
        self.fix_sigma_m = fix_sigma_m
        self.accel_sigma_m_s2 = accel_sigma_m_s2
        self.speed_sigma_m_s = speed_sigma_m_s
        self.reset()

    def reset(self) -> None:
        self._kf: KalmanFilter | None = None
        self._t_s = 0.0
        self._fix_t_s = 0.0

    def fix(self, t_s: float, x_m: float, y_m: float) -> None:
        """A fix of the target at ``(x, y)`` (the tracks' frame) at ``t_s``."""
        if self._kf is None or t_s - self._fix_t_s > self.predict_s:
            self._kf, self._t_s = cv_filter((x_m, y_m), self.fix_sigma_m, self.speed_sigma_m_s), t_s
        else:
            cv_predict(self._kf, t_s - self._t_s, self.accel_sigma_m_s2)
            self._t_s = max(self._t_s, t_s)
            self._kf.update(np.array([[x_m], [y_m]]))
        self._fix_t_s = t_s

    def at(self, t_s: float) -> tuple[float, float] | None:
        """The target's place at ``t_s`` (None: never fixed, or the last fix is too old)."""
        if self._kf is None or not 0.0 <= t_s - self._fix_t_s <= self.predict_s:
            return None
        x = self._kf.x[:, 0]
        dt = max(0.0, t_s - self._t_s)
        return float(x[0] + x[1] * dt), float(x[2] + x[3] * dt)


class DetourPlanner:
    """The way round, sweep after sweep: it starts when a barrier (a pier, a quay: returns of a body
    too large for the velocity-obstacle law to see round) stands within ``reach_m`` of the straight
    way to the target, and goes on, on the side it took, while any return still stands in it."""

    def __init__(self, params: DetourParams | None = None) -> None:
        self.params = params or DetourParams()
        self.reset()

    def reset(self) -> None:
        self._route_xy: np.ndarray | None = None  # the last path, in the tracks' frame

    def step(
        self, here_xy: tuple[float, float], grid_xy: np.ndarray, barrier_xy: np.ndarray,
        goal_xy: tuple[float, float] | None,
    ) -> Detour | None:
        """This sweep's detour; ``grid_xy``, ``barrier_xy`` and ``goal_xy`` relative to us
        (``here_xy`` in the tracks' frame), world axes."""
        p = self.params
        in_way = goal_xy is not None and line_blocked(
            grid_xy if self._route_xy is not None else barrier_xy, goal_xy, p.reach_m, p.goal_radius_m)
        if not in_way or goal_xy is None:
            self._route_xy = None
            return None
        here = np.asarray(here_xy, float)
        detour = plan(grid_xy, goal_xy, p, None if self._route_xy is None else self._route_xy - here)
        self._route_xy = None if detour is None else detour.path_xy + here
        return detour
