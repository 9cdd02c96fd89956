"""The avoidance law on hand-made scans: walls, gaps, the target and what lies beside it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from tests.unit.avoidance_world import Boat, Circle, Wall, World
from usvdash.config import AvoidanceSettings
from usvdash.pipeline.avoidance import Avoidance, AvoidanceDecision, TargetFix
from usvdash.pipeline.avoidance.law import LawParams, VelocityObstacleLaw, own_path
from usvdash.types import Setpoint, wrap_angle

S = AvoidanceSettings()


def decide(world: World, desired: Setpoint, *, u_m_s: float = 1.0, psi_rad: float = 0.0,
           fix: TargetFix | None = None, scans: int = 1) -> AvoidanceDecision:
    av = Avoidance(S)
    dec = None
    for k in range(scans):
        t = 0.1 * k
        dec = av.update(world.nav(0.0, 0.0, psi_rad, u_m_s, t), desired, fix, t)
    assert dec is not None
    return dec


def path_clearance(world: World, psi_rad: float, u_m_s: float, u0_m_s: float = 1.0,
                   psi0_rad: float = 0.0, horizon_s: float = S.horizon_s) -> float:
    """Hull-to-surface clearance along the law's motion model for a choice that is not blocked
    (``law.own_path``: the present velocity for ``reaction_s``, the turn as two chords at the mean
    of the present and the new speed, then the candidate's velocity), sampled every 0.02 s
    against the true bodies."""
    segs = own_path(psi0_rad, u0_m_s, np.array([psi_rad]), np.array([u_m_s]), S.reaction_s,
                    S.turn_rate_rad_s, horizon_s, None)
    best = math.inf
    for _t0, pos0, dur, vel, row in segs:
        j = int(row[0])
        (x0, y0), (vx, vy), d = pos0[j], vel[j], float(dur[j])
        for tau in np.append(np.arange(0.0, d, 0.02), d):
            best = min(best, world.min_clearance_m(x0 + vx * tau, y0 + vy * tau) - S.own_radius_m)
    return best


def test_the_own_path_changes_speed_at_the_boats_acceleration() -> None:
    """Backing at 0.8 m/s, a candidate ahead at 2 m/s is not 2 m/s a second later: 4.6 s to get
    there at 0.8 m/s^2 after the 0.5 s reaction (it ran into what it fled when taken at once)."""
    psi, u = np.array([0.0]), np.array([2.0])
    segs = own_path(0.0, -0.8, psi, u, 0.5, 0.8, 6.0, 0.8)
    end = sum(float(seg[3][seg[4]][0, 0] * seg[2][seg[4]][0]) for seg in segs)
    # -0.4 m in the reaction, then from -0.8 to 2 m/s in 3.5 s (-0.4 m back, +2.5 m ahead), 2 s at 2 m/s
    assert end == pytest.approx(-0.4 + (-0.8 * 3.5 + 0.4 * 3.5**2) + 2.0 * 2.0, abs=1e-6)
    at_once = own_path(0.0, -0.8, psi, u, 0.5, 0.8, 6.0, None)
    assert sum(float(seg[3][seg[4]][0, 0] * seg[2][seg[4]][0]) for seg in at_once) > end + 3.0


def test_open_water_leaves_the_setpoint_alone() -> None:
    dec = decide(World(), Setpoint(0.3, 1.5))
    assert dec.setpoint == Setpoint(0.3, 1.5) and not dec.active and not dec.blocked
    assert dec.nearest_m is None


def test_a_wall_ahead_turns_or_stops_never_into_it() -> None:
    world = World(walls=[Wall(5.0, -15.0, 5.0, 15.0)])
    dec = decide(world, Setpoint(0.0, 1.5))
    assert dec.active and dec.setpoint is not None
    sp = dec.setpoint
    assert abs(sp.psi_rad) > 0.5 or sp.u_m_s <= 0.0  # not straight on at speed
    if not dec.blocked:
        assert path_clearance(world, sp.psi_rad, sp.u_m_s) >= S.clearance_m - 0.05
    assert dec.nearest_m is not None and abs(dec.nearest_m - (5.0 - S.own_radius_m)) < 0.05


def test_a_narrow_gap_is_not_taken_and_a_wide_one_is() -> None:
    def gap(half_m: float) -> World:
        return World(walls=[Wall(6.0, -20.0, 6.0, -half_m), Wall(6.0, half_m, 6.0, 20.0)])

    narrow = decide(gap(1.0), Setpoint(0.0, 1.5))
    assert narrow.active and narrow.setpoint is not None
    sp = narrow.setpoint
    if not narrow.blocked:
        assert path_clearance(gap(1.0), sp.psi_rad, sp.u_m_s) >= S.clearance_m - 0.05
    wide = decide(gap(5.0), Setpoint(0.0, 1.5))
    assert wide.setpoint == Setpoint(0.0, 1.5) and not wide.active


def test_an_obstacle_beside_the_target_does_not_stop_the_following() -> None:
    world = World(circles=[Circle(8.0, 0.0, 0.6), Circle(6.0, 3.0, 0.5)])
    desired = Setpoint(0.0, 0.5)
    dec = decide(world, desired, u_m_s=0.5, fix=TargetFix(7.4, 0.0))
    assert dec.setpoint == desired and not dec.active
    # the same boat faster would pass the obstacle too close: then the law steps in
    fast = decide(world, Setpoint(0.4, 2.0), u_m_s=0.5, fix=TargetFix(7.4, 0.0))
    assert fast.active and fast.setpoint is not None
    if not fast.blocked:
        beside = World(circles=[world.circles[1]])  # the target has its own (short) horizon
        assert path_clearance(beside, fast.setpoint.psi_rad, fast.setpoint.u_m_s, 0.5) >= S.clearance_m - 0.05


def test_the_targets_returns_are_not_an_obstacle_while_following() -> None:
    world = World(circles=[Circle(6.0, 0.0, 0.6)])
    desired = Setpoint(0.0, 1.0)
    followed = decide(world, desired, fix=TargetFix(5.4, 0.0))
    assert followed.setpoint == desired and not followed.active
    # without the fix the same returns are a buoy ahead, and the boat keeps clear of it
    buoy = decide(world, desired, fix=None)
    assert buoy.active


def test_a_target_coming_at_us_is_avoided_with_the_clearance() -> None:
    world = World(circles=[Circle(9.0, 0.0, 0.6, vx_m_s=-1.0)])
    boat, av = Boat(u_m_s=1.0), Avoidance(S)
    closest, acted, tracked = math.inf, False, False
    for k in range(100):  # 10 s; the boat would follow straight into it
        t = 0.1 * k
        tgt = world.circles[0]
        rng = math.hypot(tgt.x_m - boat.x_m, tgt.y_m - boat.y_m)
        bearing = wrap_angle(math.atan2(tgt.y_m - boat.y_m, tgt.x_m - boat.x_m) - boat.psi_rad)
        desired = Setpoint(wrap_angle(boat.psi_rad + bearing), 1.0)
        dec = av.update(world.nav(boat.x_m, boat.y_m, boat.psi_rad, boat.u_m_s, t), desired,
                        TargetFix(rng - tgt.radius_m, bearing), t)
        acted |= dec.active
        tracked |= any(tr.is_target and tr.moving for tr in dec.tracks)
        assert dec.setpoint is not None
        for _ in range(10):
            boat.step(dec.setpoint.psi_rad, dec.setpoint.u_m_s, 0.01)
            world.step(0.01)
            closest = min(closest, world.min_clearance_m(boat.x_m, boat.y_m) - S.own_radius_m)
    assert acted and tracked
    assert closest >= S.clearance_m - 0.1, f"came within {closest:.2f} m of the target"


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-12, 12), st.floats(-12, 12), st.floats(0.2, 2.0)), min_size=1, max_size=6),
    st.floats(-math.pi, math.pi), st.floats(0.0, 2.0), st.floats(0.0, 2.0),
)
# found here: standing 1.88 m (hull) from a small buoy, thinning had dropped its nearest return
@example(bodies=[(1.875, 2.3125, 0.25)], psi_d=0.0, u_d=0.0, u0=0.0)
def test_the_chosen_candidate_never_breaches_the_clearance(
    bodies: list[tuple[float, float, float]], psi_d: float, u_d: float, u0: float,
) -> None:
    assume(all(math.hypot(x, y) > r + 0.3 for x, y, r in bodies))  # the LiDAR is outside every body
    world = World(circles=[Circle(x, y, r) for x, y, r in bodies])
    dec = decide(world, Setpoint(psi_d, u_d), u_m_s=u0)
    assert dec.setpoint is not None
    if dec.blocked:
        return
    sp = dec.setpoint
    # 0.1 m: the law sees returns, the near face of each body, 0.375 deg apart; a turn past a small
    # buoy's flank (r 0.22 m, 4 m off, passed on its far side) comes 6 cm nearer than its returns
    assert path_clearance(world, sp.psi_rad, sp.u_m_s, u0) >= S.clearance_m - 0.1


def test_blocked_backs_away_from_what_is_too_close() -> None:
    law = VelocityObstacleLaw(LawParams())
    ring = np.column_stack((1.5 + 0.1 * np.arange(-10, 11) * 0, 0.1 * np.arange(-10, 11)))  # 1.5 m ahead
    res = law.choose(0.0, 0.0, 0.0, 1.0, ring, [], np.zeros((0, 2)), (0.0, 0.0), None)
    assert res.blocked
    # whatever it picks moves away from the wall (or stops), never towards it
    assert res.u_m_s * math.cos(res.psi_rad) <= 1e-9
