"""The avoidance law: velocity obstacles on sampled candidates (Kuwata et al. 2014).

Candidates are heading x speed pairs ``(psi_c, u_c)``, ``v_c = u_c [cos psi_c, sin psi_c]``, plus
the follow setpoint itself and backing off on the present heading. The USV keeps its present
velocity ``v_0`` for ``reaction_s``, turns for ``|psi_c - psi_0| / turn_rate_rad_s`` (it cannot
turn at once) at the mean of ``u_0`` and ``u_c``, then holds ``v_c`` until the horizon ``T``; when
no candidate is safe (blocked) the escapes are judged again with the speed changing at
``accel_m_s2`` (it cannot change speed at once either: from backing to full ahead takes seconds);
an obstacle at ``p`` moving at ``v_o`` is then, relative to us, on two straight segments

    p -> p + (v_o - v_0) t_r -> ... (the turn, as two chords) -> ... + (v_o - v_c)(T - t)

(``own_path``, ``body_distances``); the candidate's clearance to it is the path's closest
distance to the origin minus both radii. Static returns are points (radius 0,
``T = horizon_s``), vessels are tracks (their radius, ``horizon_s``), the followed boat is its
own returns moving with its track over the short ``target_horizon_s`` (so closing to the
stand-off is never flagged), the full one once it comes at us (``facade``).

Hard constraint: clearance >= ``clearance_m`` to everything. COLREG constraints remove
wrong-side candidates: under a give-way rule (head-on, crossing from starboard) a candidate must
leave the other vessel on our port side, ``cross(p, v_c - v_o) <= 0`` (pass port to port, or
astern), where it comes within ``colreg_cpa_m``; a stand-on vessel (rule 17c) may not turn to port
for a vessel on its port side (``_on_port_side``), and once it acts for a crossing vessel it lets
it pass ahead (``cross(p, v_c - v_o) >= 0`` where within ``colreg_cpa_m``; the setpoint, standing
on, is exempt) instead of racing it across its bow. Among the safe candidates the cost

    J = w_v |v_c - v_d| / u_max + w_h |psi_c - psi_d| / pi + w_fov max(0, |b_t - psi_c| - fov) / pi
        + w_margin clip((clearance + margin - c) / margin, 0, 1) + w_hyst |psi_c - psi_prev| / pi
        + w_wait min(1, waited / wait_s) [|u_c| < 0.3]

(``v_d`` the follow setpoint's velocity: stopping costs as much as turning away, so the boat
goes round what blocks its way instead of waiting behind it, and the longer it has waited
the more standing still costs; ``b_t`` the target's world
bearing; ``c`` the predicted clearance: the margin keeps the boat off the edge of the
constraint, where a model error would breach it) is least. The follow setpoint wins outright
when it is safe and breaks no rule (with half the margin to spare; once avoiding, the whole
margin: no chatter at the edge). With no safe candidate the law is ``blocked``: it takes the
one that opens the distance to whatever is already too close (stop, back off, turn away) and
keeps the most otherwise, turning the way it turned before unless that is clearly worse.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usvdash.pipeline.avoidance.decision import ColregRule
from usvdash.types import wrap_angle

_Profile = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Vessel:
    """A tracked object relative to us (world axes, metres and m/s), with its rule (None: no encounter)."""

    px_m: float
    py_m: float
    vx_m_s: float
    vy_m_s: float
    radius_m: float
    rule: ColregRule | None = None


@dataclass(frozen=True)
class LawParams:
    clearance_m: float = 2.0
    own_radius_m: float = 0.85
    horizon_s: float = 6.0
    target_horizon_s: float = 1.5
    reaction_s: float = 0.5
    turn_rate_rad_s: float = 0.8
    accel_m_s2: float | None = 0.8
    margin_m: float = 1.5
    w_margin: float = 1.0
    thin_cell_m: float = 0.4
    w_wait: float = 1.0
    wait_s: float = 4.0
    u_max_m_s: float = 2.0
    u_reverse_m_s: float = -1.2
    n_headings: int = 36
    n_speeds: int = 5
    fov_rad: float = 0.52
    w_velocity: float = 1.0
    w_heading: float = 0.2
    w_fov: float = 4.0
    w_hysteresis: float = 0.3
    colreg_cpa_m: float = 10.0
    colreg_horizon_s: float = 30.0


@dataclass(frozen=True)
class LawResult:
    psi_rad: float
    u_m_s: float
    active: bool
    blocked: bool
    clearance_m: float
    """The chosen candidate's predicted clearance (hull to return, m) over its horizon."""
    reason: str | None


def _seg_dist2_xy(ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Squared distance from the origin to the segments ``a -> a + d`` (coordinates apart, broadcast;
    the square root is taken once, after the minimum over the legs)."""
    dd = -1.0 / np.maximum(dx * dx + dy * dy, 1e-12)
    t = ax * dx
    t += ay * dy
    t *= dd
    np.clip(t, 0.0, 1.0, out=t)
    x = t * dx
    x += ax
    t *= dy
    t += ay
    x *= x
    t *= t
    x += t
    return x


TARGET_THIN_ABOVE = 200
"""The target's returns are thinned (``thin_cell_m``) only above this many: a boat never spans so
many beams, and its stand-off checks (centimetres decide whether a move opens the range) stay exact."""

FOV_STEP = 0.5
"""``w_fov`` times this is the cost of any candidate that puts the target outside the camera's view:
with the default weights as much as the whole velocity cost, so a safe candidate that keeps the
target in view is taken before one that does not."""

STILL_M_S = 0.3
"""A candidate slower than this (either way) holds the boat still."""

Segment = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""One leg of the own path for ``k`` distinct rows: ``(t0 (k,), pos0 (k, 2), dur (k,), vel (k, 2),
row (n,))``, ``row[c]`` the row of candidate ``c`` (legs before the last are shared by every
candidate with the same heading, so they are computed once per heading)."""


def own_path(
    psi_0: float, u_0: float, psi: np.ndarray, u: np.ndarray, reaction_s: float, turn_rate_rad_s: float,
    horizon_s: float, accel_m_s2: float | None = None,
) -> list[Segment]:
    """The USV's predicted path per candidate, cut at ``horizon_s``.

    ``reaction_s`` at the present velocity, then the turn to ``psi_c`` as two chords (headings
    ``psi_0 + dpsi/4`` and ``psi_0 + 3 dpsi/4``, half the turn time each, at ``turn_rate_rad_s``),
    then the candidate's velocity (backing off keeps the heading: no turn). The speed goes from
    ``u_0`` to the candidate's at ``accel_m_s2`` from the end of the reaction (each chord at its
    mean speed, and a last leg on the new heading while the speed is still changing); with
    ``accel_m_s2`` None it is half way during the turn and the candidate's at once after it (a
    boat backing at 0.8 m/s taken to be at 2 m/s ahead a second later ran into what it fled).
    Legs are computed once per distinct ``(dpsi, speed)``.
    """
    n = psi.shape[0]
    dpsi_all = np.where(u < 0, 0.0, np.angle(np.exp(1j * (psi - psi_0))))
    # without a speed model the turn runs half way between u_0 and the candidate's speed
    half_way = np.where(dpsi_all == 0.0, u_0, 0.5 * (u_0 + np.maximum(u, 0.0)))
    u_key = half_way if accel_m_s2 is None else u
    pairs, row = np.unique(np.column_stack((np.round(dpsi_all, 9), np.round(u_key, 9))), axis=0,
                           return_inverse=True)
    row = row.ravel()
    dpsi, u_pair = pairs[:, 0], pairs[:, 1]
    k = dpsi.shape[0]
    half = np.abs(dpsi) / turn_rate_rad_s / 2.0
    if accel_m_s2 is None:
        legs = [
            (np.full(k, reaction_s), np.full(k, psi_0), np.full(k, u_0)),
            (half, psi_0 + dpsi / 4.0, u_pair),
            (half, psi_0 + 3.0 * dpsi / 4.0, u_pair),
        ]
    else:
        ramp = _ramp(u_0, u_pair, accel_m_s2)
        ramp_end = np.maximum(np.abs(u_pair - u_0) / accel_m_s2, 2.0 * half)
        # where the speed passes zero the boat turns back along its track: a leg's mean speed
        # would hide how far it went first (backing from 1 m/s ahead runs 0.6 m on), so split there
        stop = np.where(u_pair * u_0 < 0, abs(u_0) / accel_m_s2, np.inf)
        legs = [(np.full(k, reaction_s), np.full(k, psi_0), np.full(k, u_0))]
        for t_a, t_b, heading in ((np.zeros(k), half, psi_0 + dpsi / 4.0),
                                  (half, 2.0 * half, psi_0 + 3.0 * dpsi / 4.0),
                                  (2.0 * half, ramp_end, psi_0 + dpsi)):
            t_m = np.clip(stop, t_a, t_b)
            legs.append((t_m - t_a, heading, _mean_speed(ramp, t_a, t_m)))
            legs.append((t_b - t_m, heading, _mean_speed(ramp, t_m, t_b)))
    segs: list[Segment] = []
    t0 = np.zeros(k)
    pos = np.zeros((k, 2))
    for i, (dur, heading, speed) in enumerate(legs):
        d = np.clip(np.minimum(t0 + dur, horizon_s) - t0, 0.0, None)
        vel = np.column_stack((speed * np.cos(heading), speed * np.sin(heading)))
        if i == 0:  # the reaction leg is the same for all
            segs.append((t0[:1], pos[:1], d[:1], vel[:1], np.zeros(n, np.intp)))
        else:
            segs.append((t0, pos, d, vel, row))
        pos = pos + vel * d[:, None]
        t0 = t0 + d
    t0_c, pos_c = t0[row], pos[row]
    d = np.clip(horizon_s - t0_c, 0.0, None)
    vel = np.column_stack((u * np.cos(psi), u * np.sin(psi)))
    segs.append((t0_c, pos_c, d, vel, np.arange(n)))
    return segs


def _ramp(u_0: float, u_1: np.ndarray, accel_m_s2: float) -> tuple[_Profile, _Profile]:
    """Distance run and speed ``tau`` seconds into a speed change from ``u_0`` to ``u_1``."""
    delta = u_1 - u_0
    ramp_s = np.abs(delta) / accel_m_s2
    sign = np.sign(delta)

    def dist(tau: np.ndarray) -> np.ndarray:
        tr = np.minimum(tau, ramp_s)
        return u_0 * tau + sign * (0.5 * accel_m_s2 * tr * tr + np.abs(delta) * (tau - tr))

    def speed(tau: np.ndarray) -> np.ndarray:
        return u_0 + sign * np.minimum(accel_m_s2 * tau, np.abs(delta))

    return dist, speed


def _mean_speed(ramp: tuple[_Profile, _Profile], t_a: np.ndarray, t_b: np.ndarray) -> np.ndarray:
    """Mean speed between ``t_a`` and ``t_b`` into the speed change (the speed at ``t_a`` over no time)."""
    dist, speed = ramp
    span = t_b - t_a
    return np.where(span > 1e-9, (dist(t_b) - dist(t_a)) / np.where(span > 1e-9, span, 1.0), speed(t_a))


def body_distances(pts: np.ndarray, v_o: np.ndarray, segs: list[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """``(n, m)`` closest distance of ``m`` points moving at ``v_o`` to each candidate's path, and at its end.

    Relative to us, each leg moves a point from ``p + v_o t0 - pos0`` by ``(v_o - vel) dur``.
    """
    f32 = np.float32  # single precision: centimetres at 100 m, half the memory traffic
    px, py = pts[None, :, 0].astype(f32), pts[None, :, 1].astype(f32)
    best: np.ndarray | None = None
    ex = ey = None
    for t0, pos, dur, vel, row in segs:
        ax = px + (v_o[0] * t0 - pos[:, 0]).astype(f32)[:, None]
        ay = py + (v_o[1] * t0 - pos[:, 1]).astype(f32)[:, None]
        dx = ((v_o[0] - vel[:, 0]) * dur).astype(f32)[:, None]
        dy = ((v_o[1] - vel[:, 1]) * dur).astype(f32)[:, None]
        dist = _seg_dist2_xy(ax, ay, dx.astype(f32), dy.astype(f32))
        if dist.shape[0] != row.shape[0] or best is None:
            dist = dist[row]
        if best is None:
            best = dist
        else:
            np.minimum(best, dist, out=best)
        ex, ey = ax + dx, ay + dy
    assert best is not None and ex is not None and ey is not None
    return np.sqrt(best, out=best), np.hypot(ex, ey)


def static_distances(pts: np.ndarray, segs: list[Segment], near_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``body_distances`` for still points, exact where it matters: below ``near_m``.

    Each candidate's path lies in the box of its leg ends; a point farther than ``near_m`` from
    that box is farther than that from the path, and gets the box distance (a lower bound above
    ``near_m``: safe, and no margin cost). Only the (candidate, point) pairs near the box are
    measured against every leg, so a dense scan costs what the returns near each path cost.
    """
    f32 = np.float32
    n = segs[-1][4].shape[0]
    ends = [np.broadcast_to(segs[0][1][0], (n, 2))]
    for _t0, pos, dur, vel, row in segs:
        ends.append((pos + vel * dur[:, None])[row] if pos.shape[0] > 1 else
                    np.broadcast_to(pos[0] + vel[0] * dur[0], (n, 2)))
    way = np.stack(ends, axis=1).astype(f32)                      # (n, legs + 1, 2)
    lo, hi = way.min(axis=1), way.max(axis=1)
    px, py = pts[:, 0].astype(f32)[None, :], pts[:, 1].astype(f32)[None, :]
    gx = np.maximum(np.maximum(lo[:, :1] - px, px - hi[:, :1]), 0.0)
    gy = np.maximum(np.maximum(lo[:, 1:] - py, py - hi[:, 1:]), 0.0)
    best = gx * gx + gy * gy                                       # (n, m) squared box distance
    ci, pj = np.nonzero(best < near_m * near_m)
    if ci.size:
        qx, qy = px[0, pj], py[0, pj]
        w = way[ci]
        pair = np.full(ci.shape[0], np.inf, f32)
        for i in range(way.shape[1] - 1):
            ax, ay = w[:, i, 0] - qx, w[:, i, 1] - qy
            np.minimum(pair, _seg_dist2_xy(ax, ay, w[:, i + 1, 0] - w[:, i, 0], w[:, i + 1, 1] - w[:, i, 1]),
                       out=pair)
        best[ci, pj] = pair
    end = np.hypot(way[:, -1, :1] - px, way[:, -1, 1:] - py)
    return np.sqrt(best, out=best), end


def thin(points: np.ndarray, cell_m: float) -> np.ndarray:
    """One point per ``cell_m`` square, the one nearest us (points are relative to our position):
    a wall sampled every few centimetres costs no more than one every ``cell_m``; the clearance
    where we are is unchanged, and along a path it is over-stated by less than the cell's diagonal.
    (The first point per cell instead could drop a small buoy's nearest return and let a boat
    already inside the clearance stand as if clear.)"""
    if points.shape[0] == 0:
        return points
    nearest_first = np.argsort(np.hypot(points[:, 0], points[:, 1]), kind="stable")
    keys = np.floor(points[nearest_first] / cell_m).astype(np.int64)
    _, first = np.unique(keys[:, 0] * 1_000_003 + keys[:, 1], return_index=True)
    return points[np.sort(nearest_first[first])]


def _on_port_side(ves: Vessel, psi_0: float) -> bool:
    """The vessel lies to port of our heading (rule 17c: then do not turn to port for it)."""
    return math.sin(math.atan2(ves.py_m, ves.px_m) - psi_0) > 0


TURN_RAD = 0.17
"""A candidate heading more than this (rad) off the present one is a turn (10 deg)."""


def _turned_past(ves: Vessel, psi_0: float, psi: np.ndarray, psi_d: float, *, towards: bool) -> np.ndarray:
    """Candidates heading more than ``TURN_RAD`` off the follow heading ``psi_d`` towards the
    vessel's side (``towards``) or away from it. Away is what a give-way vessel in a crossing does
    not do (rule 15: it passes astern of a vessel on its starboard side by altering to starboard or
    slowing; a turn to port runs alongside it on a course that still closes). From the setpoint,
    not our heading: turning back to it stays open."""
    off = np.angle(np.exp(1j * (psi - psi_d)))
    to_port = _on_port_side(ves, psi_0) == towards
    return off > TURN_RAD if to_port else off < -TURN_RAD


def _crosses(ves: Vessel, v_c: np.ndarray) -> np.ndarray:
    """``cross(p, v_c - v_o)`` per candidate: > 0 leaves the vessel on our starboard side."""
    w = v_c - np.array([ves.vx_m_s, ves.vy_m_s])[None, :]
    return ves.px_m * w[:, 1] - ves.py_m * w[:, 0]


class VelocityObstacleLaw:
    """Choose a heading and speed: ``choose`` once per scan."""

    def __init__(self, params: LawParams | None = None) -> None:
        self.params = params or LawParams()
        self._prev_psi: float | None = None

    def reset(self) -> None:
        self._prev_psi = None

    def candidates(self, psi_d: float, u_d: float, psi_0: float) -> tuple[np.ndarray, np.ndarray]:
        """Headings and speeds: the setpoint first, then the grid around it, then backing off
        (on the present heading and on the setpoint's, at ``u_reverse_m_s`` and half of it: the
        way to open the range to a boat that turns back at us with the camera still on it)."""
        p = self.params
        heads = wrap_angle(psi_d) + 2.0 * np.pi * np.arange(p.n_headings) / p.n_headings
        speeds = np.linspace(0.0, p.u_max_m_s, p.n_speeds)
        hh, ss = np.meshgrid(np.append(heads, psi_0), speeds, indexing="ij")
        back = (p.u_reverse_m_s, 0.5 * p.u_reverse_m_s)
        psi = np.concatenate(([psi_d], hh.ravel(), [psi_0, psi_0, psi_d, psi_d]))
        u = np.concatenate(([u_d], ss.ravel(), [*back, *back]))
        return np.angle(np.exp(1j * psi)), u

    def choose(
        self,
        psi_0: float,
        u_0: float,
        psi_d: float,
        u_d: float,
        static_xy: np.ndarray,
        vessels: list[Vessel],
        target_xy: np.ndarray,
        target_v: tuple[float, float],
        target_bearing_world_rad: float | None,
        *,
        target_horizon_s: float | None = None,
        waited_s: float = 0.0,
    ) -> LawResult:
        """The candidate to steer; positions relative to the USV in world axes (metres).

        ``waited_s``: how long the boat has been held still by avoiding while guidance asks it
        to go; stopping costs ``w_wait`` more as that reaches ``wait_s`` (out of a dead end).
        """
        return self._choose(psi_0, u_0, psi_d, u_d, static_xy, vessels, target_xy, target_v,
                            target_bearing_world_rad, target_horizon_s, waited_s, None)

    def _choose(
        self, psi_0: float, u_0: float, psi_d: float, u_d: float, static_xy: np.ndarray,
        vessels: list[Vessel], target_xy: np.ndarray, target_v: tuple[float, float],
        target_bearing_world_rad: float | None, target_horizon_s: float | None, waited_s: float,
        accel_m_s2: float | None,
    ) -> LawResult:
        """``choose`` with the own path's speed changing at ``accel_m_s2`` (None: at once)."""
        p = self.params
        psi, u = self.candidates(psi_d, u_d, psi_0)

        def path_for(horizon_s: float) -> list[Segment]:
            return own_path(psi_0, u_0, psi, u, p.reaction_s, p.turn_rate_rad_s, horizon_s, accel_m_s2)

        colreg_path: list[list[Segment]] = []  # computed once, for the first vessel under a rule

        def colreg_hull_m(ves: Vessel) -> np.ndarray:
            """Closest hull-to-hull distance to the vessel over ``colreg_horizon_s``, per candidate."""
            if not colreg_path:
                colreg_path.append(path_for(p.colreg_horizon_s))
            near, _ = body_distances(np.array([[ves.px_m, ves.py_m]]), np.array([ves.vx_m_s, ves.vy_m_s]),
                                     colreg_path[0])
            return near[:, 0] - ves.radius_m - p.own_radius_m

        v_c = np.column_stack((u * np.cos(psi), u * np.sin(psi)))
        n = psi.shape[0]
        path_long = path_for(p.horizon_s)
        need = p.clearance_m + p.own_radius_m
        clear = np.full(n, np.inf)   # least predicted centre-to-return distance over the horizon
        score = np.full(n, np.inf)   # blocked ranking: the end distance for what is already too close
        reach = max(abs(u_0), p.u_max_m_s, abs(u_d)) * p.horizon_s + need + p.margin_m
        if static_xy.shape[0]:
            rng = np.hypot(static_xy[:, 0], static_xy[:, 1])
            pts = thin(static_xy[rng <= reach], p.thin_cell_m)
            if pts.shape[0]:
                path, end = static_distances(pts, path_long, need + p.margin_m + 0.5)
                self._fold(clear, score, path, end, np.hypot(pts[:, 0], pts[:, 1]), 0.0)
        if target_xy.shape[0]:
            if target_xy.shape[0] > TARGET_THIN_ABOVE:  # a quay taken for the target: as few points as a wall
                target_xy = thin(target_xy, p.thin_cell_m)
            horizon = p.target_horizon_s if target_horizon_s is None else target_horizon_s
            short = path_for(horizon)
            path, end = body_distances(target_xy, np.asarray(target_v, float), short)
            self._fold(clear, score, path, end, np.hypot(target_xy[:, 0], target_xy[:, 1]), 0.0)
        allowed = np.ones(n, bool)
        for ves in vessels:
            pos, vel = np.array([[ves.px_m, ves.py_m]]), np.array([ves.vx_m_s, ves.vy_m_s])
            path, end = body_distances(pos, vel, path_long)
            self._fold(clear, score, path, end, np.array([math.hypot(ves.px_m, ves.py_m)]), ves.radius_m)
            if ves.rule in ("head-on", "crossing-give-way"):
                allowed &= ~((_crosses(ves, v_c) > 0) & (colreg_hull_m(ves) < p.colreg_cpa_m))
                if ves.rule == "crossing-give-way":  # to starboard or slower (rule 15)
                    allowed &= ~_turned_past(ves, psi_0, psi, psi_d, towards=False)
            elif ves.rule == "crossing-stand-on" and _on_port_side(ves, psi_0):
                allowed &= ~(np.angle(np.exp(1j * (psi - psi_0))) > TURN_RAD)  # rule 17(c): no turn to port
                # once acting (17b), let it pass ahead: do not race it across its bow (its path)
                ahead = (_crosses(ves, v_c) < 0) & (colreg_hull_m(ves) < p.colreg_cpa_m)
                ahead[0] = False  # standing on (the setpoint) is the rule until the clearance needs acting
                allowed &= ~ahead
            elif ves.rule == "overtaken":
                # stand on (17a) until the clearance needs acting (17b), then a manoeuvre that keeps
                # clear of it until it has passed, not only over the horizon: one that weaves ahead
                # of a vessel coming up on a converging course is caught a few seconds later; no
                # turn past the follow heading towards it (across its path, the target out of
                # view), and no racing it (faster than the setpoint: into the followed boat, and
                # undone the next scan): slowing, stopping, or away
                allowed &= ~_turned_past(ves, psi_0, psi, psi_d, towards=True)
                racing = u > max(u_d, 0.0) + 0.1
                racing[0] = False
                allowed &= ~racing
                caught = colreg_hull_m(ves) < p.clearance_m + 0.5 * p.margin_m
                caught[0] = False  # standing on (the setpoint) is the rule until the clearance needs acting
                allowed &= ~caught
        clear_hull = clear - p.own_radius_m
        safe = clear_hull >= p.clearance_m
        # the setpoint wins outright with half the margin to spare (the whole once keeping clear):
        # acting early is what a boat that cannot stop or turn at once needs
        release = p.clearance_m + p.margin_m * (1.0 if self._prev_psi is not None else 0.5)
        if clear_hull[0] >= release and allowed[0]:
            self._prev_psi = None
            return LawResult(float(psi[0]), float(u[0]), False, False, float(clear_hull[0]), None)
        ok = safe & allowed
        reason = "keeping clear"
        if not ok.any() and safe.any():
            ok, reason = safe, "no rule-abiding candidate: clearance first"
        if not ok.any() and accel_m_s2 is None and p.accel_m_s2 is not None:
            # blocked: an escape is judged with the speed changing at the boat's acceleration (an
            # own path that goes from backing to full ahead at once ran into the boat it fled)
            return self._choose(psi_0, u_0, psi_d, u_d, static_xy, vessels, target_xy, target_v,
                                target_bearing_world_rad, target_horizon_s, waited_s, p.accel_m_s2)
        if not ok.any():
            ranked = np.where(np.isfinite(score), score, 1e9)
            best = int(np.argmax(ranked + 1e-3 * (u <= 0)))
            if self._prev_psi is not None:  # keep turning the way we turned unless clearly worse
                same = np.abs(np.angle(np.exp(1j * (psi - self._prev_psi)))) < 0.2
                if same.any() and ranked[same].max() >= ranked[best] - 0.3:
                    best = int(np.flatnonzero(same)[np.argmax(ranked[same])])
            self._prev_psi = float(psi[best])
            return LawResult(float(psi[best]), float(u[best]), True, True, float(clear_hull[best]),
                             "blocked: no candidate keeps the clearance")
        v_d = np.array([u_d * math.cos(psi_d), u_d * math.sin(psi_d)])
        cost = (p.w_velocity * np.hypot(*(v_c - v_d).T) / p.u_max_m_s
                + p.w_heading * np.abs(np.angle(np.exp(1j * (psi - psi_d)))) / np.pi)
        if target_bearing_world_rad is not None:
            off = np.abs(np.angle(np.exp(1j * (target_bearing_world_rad - psi))))
            # leaving the camera's view at all costs a step (a lost target stops the boat), then by how far
            cost += p.w_fov * (FOV_STEP * (off > p.fov_rad) + np.maximum(0.0, off - p.fov_rad) / np.pi)
        cost += p.w_margin * np.clip((p.clearance_m + p.margin_m - clear_hull) / p.margin_m, 0.0, 1.0)
        if waited_s > 0:
            cost += p.w_wait * min(1.0, waited_s / p.wait_s) * (np.abs(u) < STILL_M_S)
        if self._prev_psi is not None:
            cost += p.w_hysteresis * np.abs(np.angle(np.exp(1j * (psi - self._prev_psi)))) / np.pi
        best = int(np.argmin(np.where(ok, cost, np.inf)))
        self._prev_psi = float(psi[best])
        return LawResult(float(psi[best]), float(u[best]), True, False, float(clear_hull[best]), reason)

    def _fold(
        self, clear: np.ndarray, score: np.ndarray, path: np.ndarray, end: np.ndarray, now: np.ndarray,
        radius_m: float,
    ) -> None:
        """Fold ``(n, k)`` distances of ``k`` bodies into the per-candidate clearance and blocked score."""
        p = self.params
        path = path - radius_m
        inside = (now - radius_m - p.own_radius_m) < p.clearance_m
        # already too close: opening the distance ranks by where it ends, closing in ranks last
        closer = path < (now - radius_m)[None, :] - 0.05
        eff = np.where(inside[None, :], np.where(closer, path - now[None, :], end - radius_m), path)
        np.minimum(clear, path.min(axis=1), out=clear)
        np.minimum(score, eff.min(axis=1), out=score)
