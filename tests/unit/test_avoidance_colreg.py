"""COLREG rules 13-17 on hand-made encounters: the rule chosen and the manoeuvre it allows."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from tests.unit.avoidance_world import Boat, Circle, World
from usvdash.config import AvoidanceSettings
from usvdash.pipeline.avoidance import Avoidance, ColregRule
from usvdash.pipeline.avoidance.colreg import DECIDE_S, RuleBook, classify, cpa_tcpa
from usvdash.types import Setpoint

S = AvoidanceSettings()


@pytest.mark.parametrize(("p", "v", "rule"), [
    ((15.0, -15.0), (0.0, 1.5), "crossing-give-way"),   # from starboard, crossing to port
    ((15.0, 15.0), (0.0, -1.5), "crossing-stand-on"),    # from port
    ((25.0, 0.5), (-1.0, 0.0), "head-on"),
    ((10.0, 0.5), (0.5, 0.0), "overtaking"),             # slower, ahead, same course
    ((-10.0, -0.5), (2.5, 0.0), "overtaken"),            # faster, astern
])
def test_classify_by_bearing_and_course(p: tuple[float, float], v: tuple[float, float], rule: ColregRule) -> None:
    assert classify(p[0], p[1], 0.0, 1.5, v[0], v[1]) == rule
    # the same geometry turned by any heading gives the same rule
    c, s = math.cos(2.0), math.sin(2.0)
    assert classify(c * p[0] - s * p[1], s * p[0] + c * p[1], 2.0, 1.5,
                    c * v[0] - s * v[1], s * v[0] + c * v[1]) == rule


def test_cpa_and_the_encounter_window_with_hysteresis() -> None:
    cpa, tcpa = cpa_tcpa(10.0, 0.0, 1.0, 0.0)
    assert cpa == pytest.approx(0.0) and tcpa == pytest.approx(10.0)
    book = RuleBook(cpa_m=10.0, horizon_s=30.0, decide_s=0.0)
    assert book.rule(1, 15.0, 30.0, 0.0, 1.0, 0.0, 0.0) is None  # CPA 30 m: no encounter
    assert book.rule(2, 15.0, -15.0, 0.0, 1.5, 0.0, 1.5) == "crossing-give-way"
    # we turned away: the CPA opened up, but the rule holds until the vessel is passed
    assert book.rule(2, 12.0, -10.0, -0.6, 1.5, 0.0, 1.5) == "crossing-give-way"
    assert book.rule(2, -3.0, 2.0, -0.6, 1.5, 0.0, 1.5) is None  # past the CPA


def test_head_on_is_kept_as_our_turn_makes_it_look_like_crossing() -> None:
    book = RuleBook(cpa_m=10.0, horizon_s=30.0, decide_s=0.0)
    assert book.rule(3, 20.0, 1.0, 0.0, 1.0, -1.0, 0.0) == "head-on"
    # we altered 40 deg to starboard: it now lies 40+ deg on our port bow, crossing by the geometry,
    # and our CPA to it opened beyond the encounter window: still the head-on encounter until passed
    assert classify(12.0, 6.0, -0.7, 1.0, -1.0, 0.0) == "crossing-stand-on"
    assert book.rule(3, 12.0, 6.0, -0.7, 1.0, -1.0, 0.0) == "head-on"
    assert book.held(3)
    assert book.rule(3, -2.0, 6.0, -0.7, 1.0, -1.0, 0.0) is None and not book.held(3)


@dataclass(frozen=True)
class Outcome:
    rules: list[ColregRule]
    closest: float
    first_psi: float | None
    astern: bool | None
    turns: list[float]
    """The setpoint's heading off the follow heading (rad, > 0 port) at each period acting under a rule."""
    first_active_s: float | None = None


def roll_out(world: World, boat: Boat, psi_d: float, u_d: float, seconds: float) -> Outcome:
    """Step the world and a kinematic boat with the avoidance layer in the loop (10 Hz scans)."""
    av = Avoidance(S)
    rules: list[ColregRule] = []
    closest = math.inf
    first_active_psi = None
    passed_astern = None
    first_active_s = None
    turns: list[float] = []
    ves = world.circles[0]
    for k in range(int(seconds * 10)):
        t = 0.1 * k
        dec = av.update(world.nav(boat.x_m, boat.y_m, boat.psi_rad, boat.u_m_s, t), Setpoint(psi_d, u_d), None, t)
        if dec.rule is not None:
            rules.append(dec.rule)
        assert dec.setpoint is not None
        if dec.active and first_active_psi is None:
            first_active_psi = dec.setpoint.psi_rad - boat.psi_rad
            first_active_s = t
        if dec.active and dec.rule is not None:
            turns.append(math.remainder(dec.setpoint.psi_rad - psi_d, 2 * math.pi))
        for _ in range(10):
            prev_dx = ves.x_m - boat.x_m
            boat.step(dec.setpoint.psi_rad, dec.setpoint.u_m_s, 0.01)
            world.step(0.01)
            closest = min(closest, world.min_clearance_m(boat.x_m, boat.y_m) - S.own_radius_m)
            if passed_astern is None and ves.vy_m_s != 0 and prev_dx * (ves.x_m - boat.x_m) <= 0:
                # we cross its track line: astern when it is already past (ahead along its course)
                passed_astern = (ves.y_m - boat.y_m) * ves.vy_m_s > 0
    return Outcome(rules, closest, first_active_psi, passed_astern, turns, first_active_s)


def test_a_vessel_crossing_from_starboard_is_given_way_to() -> None:
    world = World(circles=[Circle(20.0, -20.0, 1.5, vx_m_s=0.0, vy_m_s=1.5)])
    out = roll_out(world, Boat(u_m_s=1.5), 0.0, 1.5, 30.0)
    assert set(out.rules) == {"crossing-give-way"}
    assert out.first_psi is not None and out.first_psi <= 0  # slows or alters to starboard
    assert out.turns and min(out.turns) < -0.1 and max(out.turns) <= 0.17  # never to port (rule 15)
    assert out.astern is True
    assert out.closest >= S.clearance_m - 0.1


def test_a_vessel_crossing_from_port_is_stood_on_for() -> None:
    world = World(circles=[Circle(20.0, 20.0, 1.5, vx_m_s=0.0, vy_m_s=-1.5)])
    av = Avoidance(S)
    boat = Boat(u_m_s=1.5)
    decisions = []
    for k in range(40):  # 4 s, the vessel still ~25 m off: keep course and speed
        t = 0.1 * k
        dec = av.update(world.nav(boat.x_m, boat.y_m, boat.psi_rad, boat.u_m_s, t), Setpoint(0.0, 1.5), None, t)
        decisions.append(dec)
        for _ in range(10):
            boat.step(0.0, 1.5, 0.01)
            world.step(0.01)
    assert decisions[-1].rule == "crossing-stand-on"
    assert all(not d.active and d.setpoint == Setpoint(0.0, 1.5) for d in decisions)
    # it does not give way: in the end the stand-on vessel acts too (rule 17b), and keeps clear
    out = roll_out(World(circles=[Circle(20.0, 20.0, 1.5, vx_m_s=0.0, vy_m_s=-1.5)]), Boat(u_m_s=1.5), 0.0, 1.5, 30.0)
    assert set(out.rules) == {"crossing-stand-on"}
    assert out.closest >= S.clearance_m - 0.1


def test_head_on_alters_to_starboard() -> None:
    world = World(circles=[Circle(30.0, 0.5, 1.0, vx_m_s=-1.0)])
    out = roll_out(world, Boat(u_m_s=1.5), 0.0, 1.5, 20.0)
    assert set(out.rules) == {"head-on"}
    assert out.first_psi is not None and out.first_psi < 0
    assert out.closest >= S.clearance_m - 0.1


def test_overtaking_keeps_clear() -> None:
    world = World(circles=[Circle(12.0, 0.5, 1.0, vx_m_s=0.4)])
    out = roll_out(world, Boat(u_m_s=1.5), 0.0, 1.5, 25.0)
    assert "overtaking" in out.rules
    assert set(out.rules) <= {"overtaking"}
    assert out.closest >= S.clearance_m - 0.1


def test_a_track_born_again_where_a_vessel_was_keeps_its_rule() -> None:
    book = RuleBook(cpa_m=10.0, horizon_s=30.0, decide_s=0.0)
    assert book.rule(1, 20.0, 0.5, 0.0, 1.5, -1.0, 0.0, world_xy=(20.0, 0.5), t_s=0.0) == "head-on"
    book.forget(set())  # the track broke up
    # 1 s later a new track where the vessel now is: geometry alone would say stand-on
    assert classify(8.0, 3.0, -0.4, 1.5, -1.0, 0.0) == "crossing-stand-on"
    assert book.rule(2, 8.0, 3.0, -0.4, 1.5, -1.0, 0.0, world_xy=(19.0, 0.5), t_s=1.0, settled=False) == "head-on"
    # elsewhere and unsettled: no rule yet
    assert book.rule(3, 8.0, -9.0, 0.0, 1.5, 0.0, 1.0, world_xy=(8.0, -9.0), t_s=1.0, settled=False) is None


def test_rule_13_is_the_bearing_not_the_speed() -> None:
    """Rule 13(b): who comes up from more than 22.5 deg abaft whose beam, closing; a speed
    compared while we gather way (or the overtaker's course converges) decides nothing."""
    b = math.radians(-123.75)  # the overtaken scene: from the starboard quarter, converging
    p = (10.0 * math.cos(b), 10.0 * math.sin(b))
    v = (1.482, 1.021)  # 1.8 m/s on a course 35 deg to port of ours
    # we still run at 2 m/s (catching up with the target), faster than it: it still comes up on us
    assert classify(p[0], p[1], 0.0, 2.0, *v) == "overtaken"
    assert classify(p[0], p[1], 0.0, 0.8, *v) == "overtaken"
    # a slow vessel ahead while we gather way: overtaking once we close on it
    assert classify(19.0, 1.6, 0.0, 0.5, 0.3, 0.0) == "overtaking"


def test_a_rule_is_decided_once_the_geometry_is_steady() -> None:
    """The followed boat's track, its velocity thrown by a cluster that split from a vessel's
    (the `overtaking` scene as the USV gathers way), is taken for a vessel on every other scan:
    by its geometry a vessel crossing from starboard, it gets no rule; a steady vessel gets its
    rule after ``DECIDE_S`` and not before."""
    book = RuleBook(cpa_m=10.0, horizon_s=30.0)
    assert book.decide_s == DECIDE_S == 1.0
    for k in range(90):  # 3 s at 30 Hz
        t = k / 30.0
        fade = math.exp(-t / 0.8)  # the filter's velocity settles on the target's (0.8, 0)
        vx, vy = 0.8 - 2.57 * fade, -1.28 * fade
        u = min(2.0, 1.2 + 0.5 * t)
        if k == 0:
            assert classify(14.0, -0.2, 0.07, u, vx, vy) == "crossing-give-way"
        if k % 2 == 0 or fade > 0.3:  # the target on the odd scans until its velocity settles
            assert book.rule(1, 14.0, -0.2, 0.07, u, vx, vy, t_s=t) is None, f"t = {t:.2f} s"
        # a slow vessel ahead as we gather way: overtaking, decided after a steady second
        rule = book.rule(2, 19.0 - (u - 0.3) * t, 1.6, 0.0, u, 0.3, 0.0, t_s=t)
        assert rule == ("overtaking" if t >= 1.0 - 1e-9 else None), f"t = {t:.2f} s"
        book.forget({1, 2})
        if k % 2 == 1 and fade <= 0.3:
            break  # (once the filter has settled it is the target, checked by the facade)


def test_a_vessel_that_crossed_ahead_and_goes_away_is_no_new_encounter() -> None:
    # it passed ahead from port and heads south away from us, abaft its beam: the CPA is now
    book = RuleBook(cpa_m=10.0, horizon_s=30.0, decide_s=0.0)
    assert book.rule(1, 5.3, -4.0, 0.0, 1.45, 0.0, -1.5) is None


def test_an_overtaker_from_the_starboard_quarter_is_stood_on_for_then_avoided() -> None:
    """Rule 13 + 17: a faster vessel comes up from 124 deg on our starboard side on a collision
    course and does not keep out of the way: we keep course and speed (17a) until the
    clearance would be breached, then act (17b), and keep 2 m."""
    b, rng, u = math.radians(-123.75), 25.0, 0.8
    v = (1.482, 1.021)  # 1.8 m/s, a course 35 deg to port of ours, closing at 1.23 m/s
    world = World(circles=[Circle(rng * math.cos(b), rng * math.sin(b), 1.0, vx_m_s=v[0], vy_m_s=v[1])])
    out = roll_out(world, Boat(u_m_s=u), 0.0, u, 30.0)
    assert set(out.rules) == {"overtaken"}
    # stood on from the rule (about 2 s in) for 6 s and more, acting only once the setpoint's own
    # predicted clearance (6 s horizon) loses its margin, before the CPA (20.4 s)
    assert out.rules and out.first_active_s is not None and 8.0 < out.first_active_s < 20.4
    assert min(out.turns) >= -0.18  # never past the follow heading towards it (to starboard)
    assert out.closest >= S.clearance_m - 0.1


def test_a_vessel_that_closes_again_before_it_is_past_keeps_its_rule() -> None:
    """We back off before a head-on vessel: the range opens (rule released), and it closes again
    on our starboard bow after we turned (crossing by the geometry), not yet past our beam: the same encounter."""
    book = RuleBook(cpa_m=10.0, horizon_s=30.0, decide_s=0.0)
    assert book.rule(1, 14.0, 1.8, 0.0, 0.5, -1.0, 0.0, t_s=0.0) == "head-on"
    assert book.rule(1, 9.3, 1.8, 0.4, -1.1, -1.0, 0.0, t_s=5.0) is None  # backing faster than it comes
    book.forget({1})
    assert classify(8.6, 2.5, 0.4, -0.5, -1.0, 0.0) == "crossing-give-way"
    assert book.rule(1, 8.6, 2.5, 0.4, -0.5, -1.0, 0.0, t_s=25.0) == "head-on"
    # another vessel, or the same one much later, is classified afresh
    book2 = RuleBook(cpa_m=10.0, horizon_s=30.0, decide_s=0.0)
    assert book2.rule(1, 14.0, 1.8, 0.0, 0.5, -1.0, 0.0, t_s=0.0) == "head-on"
    assert book2.rule(1, 9.3, 1.8, 0.4, -1.1, -1.0, 0.0, t_s=5.0) is None
    assert book2.rule(1, 8.6, 2.5, 0.4, -0.5, -1.0, 0.0, t_s=40.0) == "crossing-give-way"
