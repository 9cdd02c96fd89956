"""COLREG rules 13-17 on hand-made encounters: the rule chosen and the manoeuvre it allows."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from tests.unit.avoidance_world import Boat, Circle, World
from usvdash.config import AvoidanceSettings
from usvdash.pipeline.avoidance import Avoidance, ColregRule
from usvdash.pipeline.avoidance.colreg import RuleBook, classify, cpa_tcpa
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
    book = RuleBook(cpa_m=10.0, horizon_s=30.0)
    assert book.rule(1, 15.0, 30.0, 0.0, 1.0, 0.0, 0.0) is None  # CPA 30 m: no encounter
    assert book.rule(2, 15.0, -15.0, 0.0, 1.5, 0.0, 1.5) == "crossing-give-way"
    # we turned away: the CPA opened up, but the rule holds until the vessel is passed
    assert book.rule(2, 12.0, -10.0, -0.6, 1.5, 0.0, 1.5) == "crossing-give-way"
    assert book.rule(2, -3.0, 2.0, -0.6, 1.5, 0.0, 1.5) is None  # past the CPA


def test_head_on_is_kept_as_our_turn_makes_it_look_like_crossing() -> None:
    book = RuleBook(cpa_m=10.0, horizon_s=30.0)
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


def roll_out(world: World, boat: Boat, psi_d: float, u_d: float, seconds: float) -> Outcome:
    """Step the world and a kinematic boat with the avoidance layer in the loop (10 Hz scans)."""
    av = Avoidance(S)
    rules: list[ColregRule] = []
    closest = math.inf
    first_active_psi = None
    passed_astern = None
    ves = world.circles[0]
    for k in range(int(seconds * 10)):
        t = 0.1 * k
        dec = av.update(world.nav(boat.x_m, boat.y_m, boat.psi_rad, boat.u_m_s, t), Setpoint(psi_d, u_d), None, t)
        if dec.rule is not None:
            rules.append(dec.rule)
        if dec.active and first_active_psi is None:
            assert dec.setpoint is not None
            first_active_psi = dec.setpoint.psi_rad - boat.psi_rad
        assert dec.setpoint is not None
        for _ in range(10):
            prev_dx = ves.x_m - boat.x_m
            boat.step(dec.setpoint.psi_rad, dec.setpoint.u_m_s, 0.01)
            world.step(0.01)
            closest = min(closest, world.min_clearance_m(boat.x_m, boat.y_m) - S.own_radius_m)
            if passed_astern is None and ves.vy_m_s != 0 and prev_dx * (ves.x_m - boat.x_m) <= 0:
                # we cross its track line: astern when it is already past (ahead along its course)
                passed_astern = (ves.y_m - boat.y_m) * ves.vy_m_s > 0
    return Outcome(rules, closest, first_active_psi, passed_astern)


def test_a_vessel_crossing_from_starboard_is_given_way_to() -> None:
    world = World(circles=[Circle(20.0, -20.0, 1.5, vx_m_s=0.0, vy_m_s=1.5)])
    out = roll_out(world, Boat(u_m_s=1.5), 0.0, 1.5, 30.0)
    assert set(out.rules) == {"crossing-give-way"}
    assert out.first_psi is not None and out.first_psi < 0  # to starboard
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
    book = RuleBook(cpa_m=10.0, horizon_s=30.0)
    assert book.rule(1, 20.0, 0.5, 0.0, 1.5, -1.0, 0.0, world_xy=(20.0, 0.5), t_s=0.0) == "head-on"
    book.forget(set())  # the track broke up
    # 1 s later a new track where the vessel now is: geometry alone would say stand-on
    assert classify(8.0, 3.0, -0.4, 1.5, -1.0, 0.0) == "crossing-stand-on"
    assert book.rule(2, 8.0, 3.0, -0.4, 1.5, -1.0, 0.0, world_xy=(19.0, 0.5), t_s=1.0, settled=False) == "head-on"
    # elsewhere and unsettled: no rule yet
    assert book.rule(3, 8.0, -9.0, 0.0, 1.5, 0.0, 1.0, world_xy=(8.0, -9.0), t_s=1.0, settled=False) is None
