"""``Avoidance``: a scan + the follow setpoint + the target fix -> what the controller gets.

Per scan: segment (``segment``), pick the target's cluster (``association``), track clusters in
the world frame (``tracks``; the position fix when the navigation has one, else odometry dead
reckoned from heading and surge), give each moving vessel its COLREG rule (``colreg``), plan a way
round a pier, or round whatever the law has stalled behind (``detour``), then let the
velocity-obstacle law choose (``law``). The target's own track is also given back to guidance
(``target_range_fix``): while a detour has turned the camera off the target, the range sensor keeps
following the same boat; where nothing sees it, ``detour_fix`` says where it should be. Between
scans the last choice holds; a hold from guidance (None) stays a hold. ``events`` logs when
avoiding starts and stops, each detour and each rule change (the supervisor's log takes only its
own events; the live loop shows both).
"""

from __future__ import annotations

import math

import numpy as np

from usvdash.config import AvoidanceSettings
from usvdash.control.supervisor.events import EventLog
from usvdash.pipeline.avoidance.association import target_cluster, target_parts
from usvdash.pipeline.avoidance.colreg import RuleBook
from usvdash.pipeline.avoidance.decision import AvoidanceDecision, ColregRule, ObstacleTrack, TargetFix
from usvdash.pipeline.avoidance.detour import Detour, DetourParams, DetourPlanner, TargetPlace
from usvdash.pipeline.avoidance.law import STILL_M_S, LawParams, LawResult, VelocityObstacleLaw, Vessel
from usvdash.pipeline.avoidance.segment import Clusters, segment
from usvdash.pipeline.avoidance.tracks import ObstacleTracker, Track, TrackerParams, to_world
from usvdash.pipeline.guidance import RangeFix
from usvdash.types import LaserScan, NavState, Setpoint, wrap_angle

TARGET_JOIN_M = 2.0
"""Pieces of the scan this close to the target's cluster are the target too (m)."""

TARGET_LEAD = 0.5
"""A closing target's speed towards us is taken this much higher than the filter's (a fraction)."""

TARGET_KEEP_S = 1.0
"""Without a target fix, its track stays the target this long (s); then (occluded, perhaps by a
passing vessel whose returns its track may take) everything is an obstacle."""

OTHER_VESSEL_DV_M_S = 1.0
"""A moving piece next to the target this much faster than it (relative, m/s) is another vessel."""

BARRIER_RADIUS_FACTOR = 2.0
"""The detour starts for a body whose half-extent is this many times ``vessel_max_radius_m`` (a pier,
a quay) standing in the straight way to the target: the law alone goes round smaller ones keeping
the target in view, and waits in the corner a long one makes."""

DETOUR_KEEP_S = 1.0
"""A blind detour (``detour_fix``) is still on this long (s) after the last sweep that planned one: a
plan given up for a sweep (the target's predicted place moved) does not stop the coast."""

RULE_MIN_AGE_S = 1.0
"""A vessel's track is this old (s) before its encounter is classified (its velocity has settled)."""

_RULE_ORDER: tuple[ColregRule, ...] = (
    "head-on", "crossing-give-way", "overtaking", "crossing-stand-on", "overtaken")


class Avoidance:
    """The avoidance layer between guidance and the controller (docs/avoidance.md)."""

    def __init__(self, settings: AvoidanceSettings) -> None:
        self.settings = s = settings
        self.law = VelocityObstacleLaw(LawParams(
            clearance_m=s.clearance_m, own_radius_m=s.own_radius_m, horizon_s=s.horizon_s,
            target_horizon_s=s.target_horizon_s, reaction_s=s.reaction_s, turn_rate_rad_s=s.turn_rate_rad_s,
            accel_m_s2=s.accel_m_s2,
            margin_m=s.margin_m, w_margin=s.w_margin, w_wait=s.w_wait, wait_s=s.wait_s, u_max_m_s=s.u_max_m_s,
            u_reverse_m_s=s.u_reverse_m_s, n_headings=s.n_headings, n_speeds=s.n_speeds,
            fov_rad=s.fov_rad, w_velocity=s.w_velocity, w_heading=s.w_heading, w_fov=s.w_fov,
            w_hysteresis=s.w_hysteresis, colreg_cpa_m=s.colreg_cpa_m, colreg_horizon_s=s.colreg_horizon_s,
        ))
        self.tracker = ObstacleTracker(TrackerParams(
            gate_chi2=s.track_gate_chi2, birth_hits=s.track_birth_hits, birth_window=s.track_birth_window,
            max_misses=s.track_max_misses, moving_speed_m_s=s.moving_speed_m_s,
            vessel_max_radius_m=s.vessel_max_radius_m,
        ))
        self.rules = RuleBook(s.colreg_cpa_m, s.colreg_horizon_s)
        reach = s.own_radius_m + s.clearance_m
        self.planner = DetourPlanner(DetourParams(reach_m=reach, margin_m=s.margin_m, goal_radius_m=reach + 1.0))
        self.target_place = TargetPlace()
        self._log = EventLog(200)
        self.reset()

    @property
    def events(self) -> list[tuple[float, str]]:
        """``(t_s, text)`` of each start and stop of avoiding and each rule change, oldest first."""
        return self._log.items()

    @property
    def target_range_fix(self) -> RangeFix | None:
        """The target's cluster on the newest sweep, when its track is the target's (else None).

        Read from another thread (perception): one reference, replaced whole each sweep.
        """
        return self._range_fix

    @property
    def detour_fix(self) -> RangeFix | None:
        """Where the target should be (``TargetPlace``, seen from us) while the way round an obstacle
        has the camera off it (a pier between us), else None: guidance coasts on it, bounded by
        ``safety.detour_coast_s``. Its own prediction, a bearing and a range from us, is bent by our
        detour: after 10 s round two moored hulls it pointed 100 deg off, and refused the target's box
        when the camera saw it again.

        Read from another thread (perception): one reference, replaced whole each sweep.
        """
        return self._detour_fix

    @property
    def own_xy_m(self) -> tuple[float, float] | None:
        """The USV's position in the tracks' frame at the last update (None before the first)."""
        return self._own_xy_m

    def reset(self) -> None:
        """Forget tracks, rules and odometry (a new run or a restarted world)."""
        self._own_xy_m: tuple[float, float] | None = None
        self.tracker.reset()
        self.rules.reset()
        self.law.reset()
        self.planner.reset()
        self.target_place.reset()
        self._odo: tuple[float, float, float] | None = None  # (t_s, x_m, y_m) without a position fix
        self._scan_t_s: float | None = None
        self._last: LawResult | None = None
        self._target_track: int | None = None
        self._range_fix: RangeFix | None = None
        self._range_track: int | None = None  # the track that may give range fixes (see _fix_of)
        self._pick = 0
        self._fix_t_s: float | None = None
        self._tracks: tuple[ObstacleTrack, ...] = ()
        self._nearest_m: float | None = None
        self._rule: ColregRule | None = None
        self._state: tuple[bool, bool, ColregRule | None] = (False, False, None)
        self._waited_s = 0.0
        self._waited_t_s: float | None = None
        self._detour: Detour | None = None
        self._detour_way: tuple[tuple[float, float], ...] = ()  # the detour's path for the decision, per sweep
        self._going_round = False
        self._blind_t_s: float | None = None  # the last sweep whose detour turned the camera off the target
        self._detour_fix: RangeFix | None = None

    # ------------------------------------------------------------------ the public step
    def update(
        self, nav: NavState, desired: Setpoint | None, target: TargetFix | None, t_s: float
    ) -> AvoidanceDecision:
        """One control period: the setpoint to steer (None while guidance holds)."""
        x_m, y_m = self._own_xy_m = self._position(nav, t_s)
        scan = nav.scan
        if scan is not None and scan.t_s != self._scan_t_s:
            self._scan_t_s = scan.t_s
            self._process(scan, nav, x_m, y_m, desired, target)
        elif scan is None:
            self._last, self._tracks, self._nearest_m, self._rule = None, (), None, None
            self._range_fix = self._detour_fix = None
        res = self._last
        if desired is None:
            dec = AvoidanceDecision(t_s, None, False, False, self._rule, self._nearest_m, None,
                                    self._tracks, None)
        elif res is None or not res.active:
            dec = AvoidanceDecision(t_s, desired, False, False, self._rule, self._nearest_m,
                                    desired.psi_rad, self._tracks, None)
        else:
            dec = AvoidanceDecision(t_s, Setpoint(res.psi_rad, res.u_m_s), True, res.blocked, self._rule,
                                    self._nearest_m, res.psi_rad, self._tracks, res.reason, self._detour_way)
        self._note(dec)
        return dec

    def _note(self, dec: AvoidanceDecision) -> None:
        state = (dec.active, dec.blocked, dec.rule)
        was_active, was_blocked, was_rule = self._state
        self._state = state
        if dec.rule != was_rule:
            self._log.add(dec.t_s, f"avoidance: rule {dec.rule}" if dec.rule else "avoidance: encounter passed")
        going_round = self._detour is not None
        if going_round != self._going_round:
            self._going_round = going_round
            self._log.add(dec.t_s, "avoidance: going round an obstacle to the target" if going_round
                          else "avoidance: the straight way to the target is open")
        if dec.blocked and not was_blocked:
            self._log.add(dec.t_s, "avoidance: blocked, no heading keeps the clearance")
        elif dec.active and not was_active:
            self._log.add(dec.t_s, "avoidance: keeping clear")
        elif was_active and not dec.active:
            self._log.add(dec.t_s, "avoidance: clear, following again")

    # ------------------------------------------------------------------ one scan
    def _position(self, nav: NavState, t_s: float) -> tuple[float, float]:
        if nav.x_m is not None and nav.y_m is not None:
            return nav.x_m, nav.y_m
        if self._odo is None:
            self._odo = (t_s, 0.0, 0.0)
        t0, x, y = self._odo
        dt = max(0.0, t_s - t0)
        x += nav.u_m_s * math.cos(nav.psi_rad) * dt
        y += nav.u_m_s * math.sin(nav.psi_rad) * dt
        self._odo = (t_s, x, y)
        return x, y

    def _process(
        self, scan: LaserScan, nav: NavState, x_m: float, y_m: float, desired: Setpoint | None,
        target: TargetFix | None,
    ) -> None:
        s = self.settings
        cl = segment(scan, s.segment_gap_m, s.segment_gap_ratio, s.segment_max_skip, s.clutter_min_points)
        psi = nav.psi_rad
        pts_w = to_world(cl.points, 0.0, 0.0, psi)            # relative to us, world axes
        cen_w = to_world(cl.centroid, 0.0, 0.0, psi)
        self.tracker.step(scan.t_s, cen_w + np.array([x_m, y_m]), cl.radius_m)
        by_cluster = {tr.cluster: tr for tr in self.tracker.tracks if tr.cluster is not None}
        ruled = np.zeros(cl.n, bool)
        ruled[[j for j, tr in by_cluster.items() if self.rules.held(tr.track_id)]] = True
        # a ruled vessel is not the target, nor is anything larger than a vessel: the camera sees the
        # target over a pier, whose returns lie where its bearing points
        never = ruled | (cl.radius_m > s.vessel_max_radius_m)
        j_target = target_cluster(cl, target, s.target_gate_rad, s.target_gate_m, exclude=never)
        if target is not None:
            self._fix_t_s = scan.t_s
            if target.pick != self._pick:  # another boat: its track is yet to be found
                self._pick, self._target_track, self._range_track = target.pick, None, None
                self.target_place.reset()
                self.planner.reset()
        kept = self._fix_t_s is not None and scan.t_s - self._fix_t_s <= TARGET_KEEP_S
        if not kept:
            self._target_track = None  # lost a while: its returns are obstacles like any (a vessel may be there)
        if target is None and self._target_track is not None:  # no fix this scan: keep the track's
            # (with a fix that nothing matches, the range sensor does not see the target: a pier
            # between us hides it, and the track that had it may have been fed the pier's returns)
            j_target = next((tr.cluster for tr in self.tracker.tracks
                             if tr.track_id == self._target_track and tr.cluster is not None), None)
        target_tr = by_cluster.get(j_target) if j_target is not None else None
        self._target_track = target_tr.track_id if target_tr is not None else (
            self._target_track if target is None else None)
        alive = {tr.track_id for tr in self.tracker.tracks}  # a rule lives as long as its track
        if target is not None and target.source != "range" and target_tr is not None and not self._under_way():
            self._range_track = target_tr.track_id  # the target's track died or stopped: the camera's is the new one
        self._range_fix = self._fix_of(cl, cen_w, by_cluster, scan.t_s)
        parts = target_parts(cl, j_target, TARGET_JOIN_M) if j_target is not None else np.zeros(cl.n, bool)
        for j, tr in by_cluster.items():  # a vessel passing close by the target is not a piece of it
            if parts[j] and j != j_target and self._other_vessel(tr, target_tr):
                parts[j] = False
        target_ids = {tr.track_id for j, tr in by_cluster.items() if parts[j]}
        keep = ~parts[cl.label] if cl.n else np.ones(0, bool)
        vessels: list[Vessel] = []
        tracks: list[ObstacleTrack] = []
        for tr in self.tracker.confirmed():
            is_target = tr.track_id == self._target_track or tr.track_id in target_ids
            # a ruled vessel stays one while its speed estimate dips (it slows, its track is re-fed)
            moving = self.tracker.is_moving(tr) or (not is_target and self.rules.held(tr.track_id))
            rule: ColregRule | None = None
            px, py = tr.xy[0] - x_m, tr.xy[1] - y_m
            vx, vy = tr.v
            if moving and not is_target:
                rule = self.rules.rule(tr.track_id, px, py, psi, nav.u_m_s, vx, vy, world_xy=tr.xy, t_s=scan.t_s,
                                       settled=scan.t_s - tr.born_t_s >= RULE_MIN_AGE_S)  # a rule is kept
                if tr.cluster is not None:
                    keep &= cl.label != tr.cluster  # its returns are the vessel, checked as one body
                    vessels.append(Vessel(px, py, vx, vy, tr.radius_m, rule))
            tracks.append(ObstacleTrack(tr.track_id, tr.xy[0], tr.xy[1], vx, vy, tr.radius_m,
                                        moving, is_target, rule))
        self.rules.forget(alive)
        self._tracks = tuple(tracks)
        rules = {t.rule for t in tracks if t.rule is not None}  # a vessel missed for a scan keeps its rule
        self._rule = next((r for r in _RULE_ORDER if r in rules), None)
        self._nearest_m = _nearest(cl, scan, s.own_radius_m)
        if desired is None:
            self._last, self._detour, self._detour_fix, self._detour_way = None, None, None, ()
            return
        target_xy = pts_w[parts[cl.label]] if j_target is not None else np.zeros((0, 2))
        target_v = target_tr.v if target_tr is not None and target_tr.confirmed else (0.0, 0.0)
        target_v = self._turning_back(target_xy, target_v)
        bearing_w = wrap_angle(psi + target.bearing_rad) if target is not None else None
        static_xy = pts_w[keep]
        goal = self._goal(target, psi, x_m, y_m, scan.t_s)
        # the detour starts for a barrier in the straight way, a pier or a quay: twice the largest vessel
        # (hulls moored either side of a gap the target passes through make one cluster with it, as
        # long as a vessel and a half); or, once the law has held the boat still for wait_s, for any
        # return there (it waits in front of a buoy with the target in view, and the target runs away)
        barrier = (cl.radius_m > BARRIER_RADIUS_FACTOR * s.vessel_max_radius_m)[cl.label] & keep \
            if cl.n else np.zeros(0, bool)
        stalled = self._waited_s >= s.wait_s
        # the planner routes round every return of this sweep: the target's own (a hull it passes
        # close by can share its cluster) and the vessels' (a moored hull's track, its visible centroid
        # sliding as we go round it, can look under way); the law keeps the clearance to their motion
        self._detour = detour = self.planner.step(
            (x_m, y_m), pts_w, static_xy if stalled else pts_w[barrier], goal) if s.detour else None
        self._detour_way = () if detour is None else tuple((x, y) for x, y in detour.path_xy[::2].tolist())
        psi_d, u_d, fov_w = desired.psi_rad, desired.u_m_s, bearing_w
        if detour is not None and bearing_w is not None:
            # guidance's speed is for the straight range; the way round is longer
            psi_d, u_d = detour.heading_rad, max(u_d, s.detour_speed_m_s)
            if abs(wrap_angle(bearing_w - psi_d)) > s.fov_rad:  # the way round turns the camera off it:
                fov_w = None  # keeping it in view costs nothing (guidance coasts, supervisor-bounded)
        self._last = res = self.law.choose(
            psi, nav.u_m_s, psi_d, u_d, static_xy, vessels, target_xy, target_v, fov_w,
            target_horizon_s=self._target_horizon(target_xy, target_v), waited_s=self._waited_s)
        if detour is not None and not res.active:  # the law took the detour's heading as it was
            res = LawResult(res.psi_rad, res.u_m_s, True, False, res.clearance_m, "going round an obstacle")
            self._last = res
        if detour is not None and bearing_w is not None and max(
                abs(wrap_angle(bearing_w - psi)), abs(wrap_angle(bearing_w - res.psi_rad))) > s.fov_rad:
            self._blind_t_s = scan.t_s  # going round has the camera (or will have it) off the target
        blind = self._blind_t_s is not None and scan.t_s - self._blind_t_s <= DETOUR_KEEP_S
        self._detour_fix = RangeFix(scan.t_s, math.hypot(*goal), math.atan2(goal[1], goal[0])) \
            if blind and goal is not None else None
        dt = 0.0 if self._waited_t_s is None else max(0.0, scan.t_s - self._waited_t_s)
        held = res.active and abs(nav.u_m_s) < STILL_M_S and desired.u_m_s > 2 * STILL_M_S
        self._waited_s = self._waited_s + dt if held else max(0.0, self._waited_s - dt)
        self._waited_t_s = scan.t_s

    def _goal(
        self, target: TargetFix | None, psi: float, x_m: float, y_m: float, t_s: float
    ) -> tuple[float, float] | None:
        """Where the target is now, relative to us (world axes), for the detour (``TargetPlace``)."""
        if target is None:
            return None
        if target.source != "predicted" and target.range_m is not None and math.isfinite(target.range_m):
            b = psi + target.bearing_rad
            self.target_place.fix(t_s, x_m + target.range_m * math.cos(b), y_m + target.range_m * math.sin(b))
        place = self.target_place.at(t_s)
        return None if place is None else (place[0] - x_m, place[1] - y_m)

    def _under_way(self) -> bool:
        """Whether the target's range track lives and moves (a buoy or a pier end that took over the
        track of a boat passing close by it stands still)."""
        tr = next((tr for tr in self.tracker.tracks if tr.track_id == self._range_track), None)
        return tr is not None and self.tracker.is_moving(tr)

    def _fix_of(self, cl: Clusters, cen_w: np.ndarray, by_cluster: dict[int, Track], t_s: float) -> RangeFix | None:
        """The target's LiDAR track as a fix: the track the camera's fix was matched to (or guidance's
        prediction within its coast after a loss), followed by its id for as long as it lives.
        A new track is taken only once that one has died or stopped, never while guidance follows the
        range sensor (its fixes would pick whatever lies where they point), and never while the
        camera's box sits on another object: the fix then shows where the target really is. It must be
        confirmed, have got a cluster this sweep and carry no COLREG rule."""
        j = next((j for j, tr in by_cluster.items() if tr.track_id == self._range_track), None)
        if j is None:
            return None
        tr = by_cluster[j]
        if not tr.confirmed or self.rules.held(tr.track_id):
            return None
        dx, dy = (float(v) for v in cen_w[j])
        return RangeFix(t_s, math.hypot(dx, dy), math.atan2(dy, dx), float(cl.radius_m[j]),
                        self.tracker.is_moving(tr))

    def _other_vessel(self, tr: Track, target_tr: Track | None) -> bool:
        """A confirmed track with a COLREG rule, or moving unlike the target's: another vessel."""
        if not tr.confirmed:
            return False
        if self.rules.held(tr.track_id):
            return True
        if target_tr is None or not target_tr.confirmed or not self.tracker.is_moving(tr):
            return False
        return math.hypot(tr.v[0] - target_tr.v[0], tr.v[1] - target_tr.v[1]) > OTHER_VESSEL_DV_M_S

    def _turning_back(self, target_xy: np.ndarray, v: tuple[float, float]) -> tuple[float, float]:
        """The target's velocity, its part towards us grown by ``TARGET_LEAD`` while it closes.

        A boat that turns back towards us is still speeding up when the constant-velocity filter
        (a second behind a manoeuvre) first sees it closing; following up to the stand-off (the
        target running away) is unchanged.
        """
        if target_xy.shape[0] == 0:
            return v
        cx, cy = target_xy.mean(axis=0)
        rng = max(math.hypot(cx, cy), 1e-6)
        closing = -(v[0] * cx + v[1] * cy) / rng
        if closing <= 0.2:
            return v
        extra = TARGET_LEAD * closing
        return v[0] - extra * cx / rng, v[1] - extra * cy / rng

    def _target_horizon(self, target_xy: np.ndarray, target_v: tuple[float, float]) -> float:
        """Short while the target runs ahead; the full horizon once its own motion threatens us.

        Its returns moved by its velocity over ``horizon_s`` (we standing still): when they pass
        within ``clearance_m + margin_m`` of our hull, or it comes at us faster than 0.5 m/s, the
        followed boat is a vessel like any other; otherwise following up to the stand-off is
        never flagged.
        """
        s = self.settings
        vx, vy = target_v
        if target_xy.shape[0] == 0 or math.hypot(vx, vy) < s.moving_speed_m_s:
            return s.target_horizon_s
        dx, dy = vx * s.horizon_s, vy * s.horizon_s
        t = np.clip(-(target_xy[:, 0] * dx + target_xy[:, 1] * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        cpa = float(np.hypot(target_xy[:, 0] + t * dx, target_xy[:, 1] + t * dy).min()) - s.own_radius_m
        cx, cy = target_xy.mean(axis=0)
        closing = -(vx * cx + vy * cy) / max(math.hypot(cx, cy), 1e-6)
        if cpa < s.clearance_m + s.margin_m or closing > 0.5:
            return s.horizon_s
        return s.target_horizon_s


def _nearest(cl: Clusters, scan: LaserScan, own_radius_m: float) -> float | None:
    if cl.n == 0:
        return None
    return float(cl.nearest_m.min()) - own_radius_m
