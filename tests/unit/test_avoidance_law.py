"""The avoidance law on hand-made scans: walls, gaps, the target and what lies beside it."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tests.unit.avoidance_world import Boat, Circle, Wall, World
from usvdash.config import AvoidanceSettings
from usvdash.pipeline.avoidance import Avoidance, AvoidanceDecision, TargetFix
from usvdash.pipeline.avoidance.law import LawParams, VelocityObstacleLaw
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
    """Hull-to-surface clearance along the law's motion model, sampled every 0.02 s.

    The model (``law.own_path``): the present velocity for ``reaction_s``, the turn as two chords
    at the mean of the present and the new speed, then the candidate's velocity.
    """
    x = y = 0.0
    best = math.inf
    dpsi = 0.0 if u_m_s < 0 else float(np.angle(np.exp(1j * (psi_rad - psi0_rad))))  # the law's turn side
    half = abs(dpsi) / S.turn_rate_rad_s / 2
    u_turn = u0_m_s if dpsi == 0 else 0.5 * (u0_m_s + max(u_m_s, 0.0))
    legs = [(S.reaction_s, psi0_rad, u0_m_s), (half, psi0_rad + dpsi / 4, u_turn),
            (half, psi0_rad + 3 * dpsi / 4, u_turn), (math.inf, psi_rad, u_m_s)]
    t, dt = 0.0, 0.02
    for dur, psi, u in legs:
        end = min(t + dur, horizon_s)
        while t < end - 1e-12:
            step = min(dt, end - t)
            best = min(best, world.min_clearance_m(x, y) - S.own_radius_m)
            x += u * math.cos(psi) * step
            y += u * math.sin(psi) * step
            t += step
    return min(best, world.min_clearance_m(x, y) - S.own_radius_m)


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
    assert path_clearance(world, sp.psi_rad, sp.u_m_s, u0) >= S.clearance_m - 0.05


def test_blocked_backs_away_from_what_is_too_close() -> None:
    law = VelocityObstacleLaw(LawParams())
    ring = np.column_stack((1.5 + 0.1 * np.arange(-10, 11) * 0, 0.1 * np.arange(-10, 11)))  # 1.5 m ahead
    res = law.choose(0.0, 0.0, 0.0, 1.0, ring, [], np.zeros((0, 2)), (0.0, 0.0), None)
    assert res.blocked
    # whatever it picks moves away from the wall (or stops), never towards it
    assert res.u_m_s * math.cos(res.psi_rad) <= 1e-9
