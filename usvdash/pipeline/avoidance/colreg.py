"""COLREG rules 13-17 for a small power-driven vessel: which encounter is this, and who gives way.

Only an encounter counts: closest point of approach at the present velocities ``CPA < cpa_m``
and ``MIN_TCPA_S < TCPA < horizon_s``, with (relative position ``p``, our velocity relative to the other
``w = v_own - v_other``)

    TCPA = p . w / |w|^2,    CPA = |p - w TCPA|.

With ``beta`` the other vessel's bearing off our bow (> 0 port), ``beta'`` ours off its bow and
``dpsi`` its course minus ours (angles wrapped to (-pi, pi]):

- rule 13, ``overtaking``: we come up on it (closing, ``TCPA > 0``) from more than 22.5 deg abaft
  its beam (``|beta'| > 112.5``); ``overtaken``: it comes up so on us (``|beta| > 112.5``). Rule
  13(b) defines overtaking by that bearing alone: no speed is compared (ours is not the one that
  counts while we are still gathering way, and closing already says who comes up on whom).
- rule 14, ``head-on``: nearly reciprocal courses (``|dpsi| > 180 - 15 deg``) and it lies ahead
  (``|beta| < 20 deg``): both alter to starboard.
- rule 15, crossing: it is on our starboard side (``beta < 0``): ``crossing-give-way`` (keep out of
  its way, pass astern); on our port side: ``crossing-stand-on`` (rule 17: keep course and speed).

``RuleBook`` decides an encounter's rule once its geometry is steady: the same rule, the track's
velocity within ``STEADY_M_S`` (or ``STEADY_FRACTION`` of its speed) of where it was, on every scan
for ``decide_s`` while the track is a moving vessel (a track that was the target, or still, for a
scan starts again: the followed boat's track, its velocity thrown by a cluster that split from a
vessel's, is no crossing vessel). It then keeps the rule until the CPA is passed (TCPA <= 0, or
the vessel no longer closes within ``2 horizon_s``): the COLREG decision is taken once per
encounter, and the geometry our own manoeuvre changes (a head-on vessel that, once we alter to
starboard, lies on our port bow as if crossing) does not classify it again (rule 13(d) for an
overtaking vessel); nor does a vessel that closes again within ``RECALL_S`` before it got past our
beam (we backed off before it, the range opened for a while).
"""

from __future__ import annotations

import math

from usvdash.pipeline.avoidance.decision import ColregRule
from usvdash.types import wrap_angle

ABAFT_RAD = math.radians(112.5)
HEAD_ON_COURSE_RAD = math.radians(165.0)
HEAD_ON_BEARING_RAD = math.radians(20.0)

STILL_M_S = 0.05
"""A vessel slower than this has no course, hence no beam to be abaft of."""

GIVE_WAY: frozenset[ColregRule] = frozenset({"head-on", "crossing-give-way", "overtaking"})
"""Rules under which we must keep out of the way (the side constraints of ``law``)."""


def cpa_tcpa(px: float, py: float, wx: float, wy: float) -> tuple[float, float]:
    """CPA (m) and TCPA (s) of a vessel at relative position ``p`` with our relative velocity ``w``."""
    w2 = wx * wx + wy * wy
    if w2 < 1e-9:
        return math.hypot(px, py), math.inf
    t = (px * wx + py * wy) / w2
    return math.hypot(px - wx * t, py - wy * t), t


def classify(
    px: float, py: float, psi_own_rad: float, u_own_m_s: float, vx_m_s: float, vy_m_s: float
) -> ColregRule:
    """The rule for a vessel at world offset ``p`` moving at ``v``, from us heading ``psi`` at ``u``."""
    beta = wrap_angle(math.atan2(py, px) - psi_own_rad)
    psi_other = math.atan2(vy_m_s, vx_m_s)
    speed_other = math.hypot(vx_m_s, vy_m_s)
    beta_other = wrap_angle(math.atan2(-py, -px) - psi_other)  # our bearing off its bow
    # closing: the range falls at the present velocities (TCPA > 0)
    closing = px * (u_own_m_s * math.cos(psi_own_rad) - vx_m_s) + py * (u_own_m_s * math.sin(psi_own_rad) - vy_m_s) > 0
    if closing and abs(beta_other) > ABAFT_RAD and speed_other > STILL_M_S:
        return "overtaking"
    if closing and abs(beta) > ABAFT_RAD:
        return "overtaken"
    if abs(wrap_angle(psi_other - psi_own_rad)) > HEAD_ON_COURSE_RAD and abs(beta) < HEAD_ON_BEARING_RAD:
        return "head-on"
    return "crossing-give-way" if beta < 0 else "crossing-stand-on"


DECIDE_S = 1.0
"""An encounter's geometry is steady this long (s) before its rule is decided (``RuleBook``)."""
STEADY_M_S = 0.3
"""...the track's velocity staying within this (m/s) of where it was when the wait began..."""
STEADY_FRACTION = 0.25
"""...or within this fraction of its speed, whichever is more."""

MIN_TCPA_S = 2.0
"""A new encounter's CPA is at least this far ahead (s): one closer is being passed, not met (a
vessel that crossed ahead and goes away abaft our beam); the clearance still holds for it."""

RECALL_S = 30.0
"""A vessel whose rule was released (the range opening: we backed off before it) and that closes
again within this long (s), still on the same side of our beam, is the same encounter: same rule."""


def _forward_of_beam(px: float, py: float, psi_own_rad: float) -> bool:
    """The vessel at ``p`` (world axes, relative) lies forward of our beam."""
    return px * math.cos(psi_own_rad) + py * math.sin(psi_own_rad) > 0


INHERIT_M = 4.0
"""A new track this close (m) to where a ruled vessel's track died is that vessel: same rule."""
INHERIT_S = 5.0
"""...if that track died at most this long ago (s)."""


class RuleBook:
    """Each vessel track's rule, held until its CPA is passed (hysteresis).

    A vessel's track can break up (a long hull seen at close range) and be born again under a new
    id: a new track next to a ruled one, or where a ruled one died (within ``INHERIT_M``, its motion extrapolated, at
    most ``INHERIT_S`` ago) inherits its rule instead of being classified again mid-manoeuvre.
    """

    def __init__(self, cpa_m: float, horizon_s: float, decide_s: float = DECIDE_S) -> None:
        self.cpa_m, self.horizon_s, self.decide_s = cpa_m, horizon_s, decide_s
        self._rules: dict[int, ColregRule] = {}
        self._pending: dict[int, tuple[ColregRule, float, float, float]] = {}  # rule, since, vx, vy
        self._touched: set[int] = set()
        self._released: dict[int, tuple[ColregRule, float, bool]] = {}  # rule, when, forward of the beam
        self._seen: dict[int, tuple[float, float, float, float, float]] = {}
        self._orphans: list[tuple[ColregRule, float, float, float, float, float]] = []

    def reset(self) -> None:
        self._rules.clear()
        self._pending.clear()
        self._touched.clear()
        self._released.clear()
        self._seen.clear()
        self._orphans.clear()

    def rule(
        self, track_id: int, px: float, py: float, psi_own_rad: float, u_own_m_s: float,
        vx_m_s: float, vy_m_s: float, *, world_xy: tuple[float, float] = (0.0, 0.0), t_s: float = 0.0,
        settled: bool = True,
    ) -> ColregRule | None:
        """The rule of this vessel now (None: no encounter, or not yet decided); a new rule only for
        a ``settled`` track whose geometry has been steady for ``decide_s``."""
        wx = u_own_m_s * math.cos(psi_own_rad) - vx_m_s
        wy = u_own_m_s * math.sin(psi_own_rad) - vy_m_s
        cpa, tcpa = cpa_tcpa(px, py, wx, wy)
        held = self._rules.get(track_id)
        if held is None:
            held = self._inherit(world_xy, t_s)
            if held is not None:
                self._rules[track_id] = held
        if held is not None:
            # our own manoeuvre widens the CPA: the rule holds until the vessel is passed
            if tcpa <= 0 or tcpa > 2 * self.horizon_s:
                del self._rules[track_id]
                self._seen.pop(track_id, None)
                self._released[track_id] = (held, t_s, _forward_of_beam(px, py, psi_own_rad))
                return None
            self._seen[track_id] = (*world_xy, vx_m_s, vy_m_s, t_s)
            return held
        if not (settled and cpa < self.cpa_m and MIN_TCPA_S < tcpa < self.horizon_s):
            self._pending.pop(track_id, None)
            return None
        back = self._released.pop(track_id, None)
        if back is not None and t_s - back[1] <= RECALL_S and back[2] == _forward_of_beam(px, py, psi_own_rad):
            # the same vessel closing again before it got past our beam: the same encounter
            self._rules[track_id] = back[0]
            self._seen[track_id] = (*world_xy, vx_m_s, vy_m_s, t_s)
            return back[0]
        rule = classify(px, py, psi_own_rad, u_own_m_s, vx_m_s, vy_m_s)
        self._touched.add(track_id)
        pend = self._pending.get(track_id)
        if pend is None or pend[0] != rule or math.hypot(vx_m_s - pend[2], vy_m_s - pend[3]) > max(
                STEADY_M_S, STEADY_FRACTION * math.hypot(pend[2], pend[3])):
            pend = self._pending[track_id] = (rule, t_s, vx_m_s, vy_m_s)  # (again) from here
        if t_s - pend[1] < self.decide_s - 1e-9:
            return None
        del self._pending[track_id]
        self._rules[track_id] = rule
        self._seen[track_id] = (*world_xy, vx_m_s, vy_m_s, t_s)
        return rule

    def held(self, track_id: int) -> bool:
        """This track's encounter has a rule that still holds (its CPA not yet passed)."""
        return track_id in self._rules

    def _inherit(self, xy: tuple[float, float], t_s: float) -> ColregRule | None:
        self._orphans = [o for o in self._orphans if t_s - o[5] <= INHERIT_S]
        for k, (x, y, vx, vy, t0) in self._seen.items():  # a piece of a ruled vessel still tracked
            dt = t_s - t0
            if dt <= INHERIT_S and math.hypot(xy[0] - (x + vx * dt), xy[1] - (y + vy * dt)) <= INHERIT_M:
                return self._rules[k]
        for i, (rule, x, y, vx, vy, t0) in enumerate(self._orphans):
            dt = t_s - t0
            if math.hypot(xy[0] - (x + vx * dt), xy[1] - (y + vy * dt)) <= INHERIT_M:
                del self._orphans[i]
                return rule
        return None

    def forget(self, alive: set[int]) -> None:
        """Once per scan, after ``rule`` for each vessel: drop the rules of tracks that died (kept a
        while for a track born again), and the waits of tracks not asked this scan (the target's,
        a still one's: their geometry was not steady)."""
        for k in [k for k in self._pending if k not in self._touched]:
            del self._pending[k]
        for k in [k for k in self._released if k not in alive]:
            del self._released[k]
        self._touched.clear()
        for k in [k for k in self._rules if k not in alive]:
            seen = self._seen.pop(k, None)
            if seen is not None:
                self._orphans.append((self._rules[k], *seen))
            del self._rules[k]
