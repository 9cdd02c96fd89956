"""The keep-in area: GeoJSON in, the geometry, the coasting distance, gate rule 5a and the latch."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from usvdash.config import KeepInSettings, SafetySettings, Settings
from usvdash.control.mixer import Mixer
from usvdash.control.supervisor import GateInputs, Supervisor, SupervisorError, ThrustLimits, TrackingHealth, gate
from usvdash.control.supervisor.keep_in import (
    KeepIn,
    KeepInArea,
    KeepInView,
    coast_distance_m,
    parse_polygon,
    path_inside,
    point_in_polygon,
)
from usvdash.errors import ConfigError
from usvdash.types import NavState, Thrust

SQUARE = {"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]]}
# a U: the notch x 4..6, y 3..10 is outside
U_RING = [[0, 0], [10, 0], [10, 10], [6, 10], [6, 3], [4, 3], [4, 10], [0, 10], [0, 0]]
HOLE = [[4, 4], [6, 4], [6, 6], [4, 6], [4, 4]]
LIMITS = ThrustLimits()
AUTO = Thrust(30.0, 20.0)
TRACKING = TrackingHealth(verdict="tracking", frame_age_s=0.05, confirmed_frames=10, camera_hz=30.0)
INSIDE = KeepInView(inside=True, stops_inside=True, stop_distance_m=1.0, target_inside=True)


# ---------------------------------------------------------------- GeoJSON
def test_a_polygon_and_a_feature_of_one_parse_to_closed_rings() -> None:
    rings = parse_polygon(SQUARE)
    assert rings == (((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0), (0.0, 0.0)),)
    assert parse_polygon({"type": "Feature", "properties": {}, "geometry": SQUARE}) == rings


def poly(*ring: object) -> dict[str, object]:
    return {"type": "Polygon", "coordinates": [list(ring)]}


@pytest.mark.parametrize(("obj", "match"), [
    ([1, 2], r"^area: must be a GeoJSON Polygon object, got list$"),
    ({"type": "LineString", "coordinates": []}, r"^area\.type: must be 'Polygon'"),
    ({"type": "Polygon"}, r"^area\.coordinates: must be a non-empty list of rings$"),
    (poly([0, 0], [1, 0], [0, 0]), r"^area\.coordinates\[0\]: a ring needs at least 4"),
    (poly([0, 0], [1, 0], [1, 1], [0, 1]), r"^area\.coordinates\[0\]: a ring must be closed"),
    (poly([0, 0], [1, 0], ["x", 1], [0, 0]), r"^area\.coordinates\[0\]\[2\]: a position"),
    (poly([0, 0], [1, 0], [1, float("nan")], [0, 0]), r"\[0\]\[2\]: .*finite"),
    (poly([0, 0], [1, 1], [2, 2], [0, 0]), r"^area\.coordinates\[0\]: the exterior ring encloses no area$"),
    ({"type": "Feature", "geometry": None}, r"^area\.geometry: must be a GeoJSON Polygon object"),
])
def test_malformed_geojson_names_the_field_and_the_reason(obj: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_polygon(obj)


def test_settings_check_the_area_at_load() -> None:
    with pytest.raises(ValueError, match=r"safety\.keep_in\.area\.coordinates\[0\]: a ring must be closed"):
        KeepInSettings(area={"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 1]]]})
    assert Settings.model_validate({"safety": {"keep_in": {"area": SQUARE}}}).safety.keep_in.area == SQUARE


# ---------------------------------------------------------------- geometry
def test_points_in_a_concave_polygon_and_a_hole() -> None:
    u = parse_polygon({"type": "Polygon", "coordinates": [U_RING]})
    assert point_in_polygon((2, 8), u) and point_in_polygon((8, 8), u) and point_in_polygon((5, 1), u)
    assert not point_in_polygon((5, 8), u) and not point_in_polygon((-1, 5), u) and not point_in_polygon((11, 5), u)
    holed = parse_polygon({"type": "Polygon", "coordinates": [SQUARE["coordinates"][0], HOLE]})
    assert point_in_polygon((2, 2), holed) and not point_in_polygon((5, 5), holed)


def test_a_path_across_the_notch_leaves_though_both_ends_are_inside() -> None:
    u = parse_polygon({"type": "Polygon", "coordinates": [U_RING]})
    assert not path_inside((2, 8), (8, 8), u)  # straight over the notch
    assert path_inside((2, 1), (8, 1), u)  # below it
    assert not path_inside((2, 8), (12, 8), u)


def test_the_max_distance_counts_from_the_start_point() -> None:
    area = KeepInArea(max_distance_m=5.0)
    assert area.contains((3, 4), (0, 0)) and not area.contains((3, 4.1), (0, 0))
    assert not area.contains((0, 0), None)  # no start point yet: not known to be inside
    both = KeepInArea(parse_polygon(SQUARE), max_distance_m=3.0)
    assert both.contains((2, 2), (1, 1)) and not both.contains((5, 5), (1, 1))


def test_the_coasting_distance_integrates_linear_and_quadratic_drag() -> None:
    m, d1, d2 = 42.0, 16.7, 5.6
    d = coast_distance_m(1.5, m, d1, d2)
    # Euler integration of m u' = -(d1 u + d2 u^2) from 1.5 m/s to (nearly) a standstill
    u, x, dt = 1.5, 0.0, 1e-4
    while u > 1e-5:
        x += u * dt
        u -= dt * (d1 * u + d2 * u * u) / m
    assert d == pytest.approx(x, rel=1e-3) and 2.0 < d < 4.0
    assert coast_distance_m(0.05, m, d1, d2, stop_m_s=0.1) == 0.0
    assert coast_distance_m(-1.5, m, d1, d2) == d  # backing: the same distance astern
    assert coast_distance_m(1.5, m, d1, 0.0) == pytest.approx(m * 1.5 / d1)
    assert coast_distance_m(1.5, m, 0.0, d2) == pytest.approx(m / d2 * math.log(15.0))  # to 0.1 m/s
    assert coast_distance_m(float("nan"), m, d1, d2) == math.inf


def test_the_stopping_distance_counts_the_thrust_still_in_flight() -> None:
    plain = make_keep_in()
    lagged = KeepIn(KeepInArea(), mass_kg=42.0, drag_lin_n_s_m=16.7, drag_quad_n_s2_m2=5.6,
                    accel_m_s2=2.4, reaction_s=0.2)
    u = 1.0 + 2.4 * 0.2  # full thrust for 0.2 s more, then coasting
    assert lagged.stop_distance_m(1.0) == pytest.approx(u * 0.2 + plain.stop_distance_m(u))
    assert lagged.stop_distance_m(0.0) > 0.1


# ---------------------------------------------------------------- the view
def make_keep_in(**area: object) -> KeepIn:
    return KeepIn(KeepInArea(**area), mass_kg=42.0, drag_lin_n_s_m=16.7, drag_quad_n_s2_m2=5.6)  # type: ignore[arg-type]


def test_the_view_looks_ahead_by_the_coasting_distance_and_the_margin() -> None:
    k = make_keep_in(rings=parse_polygon(SQUARE), margin_m=1.0)
    stop = k.stop_distance_m(1.0)
    v = k.view(8.9 - stop, 5.0, 0.0, 1.0, (5.0, 5.0))  # heading east, stops at 9.9 m with the margin
    assert v is not None and v.inside and v.stops_inside and v.target_inside
    v = k.view(9.1 - stop, 5.0, 0.0, 1.0, None)
    assert v is not None and v.inside and not v.stops_inside and v.target_inside is None
    v = k.view(9.1 - stop, 5.0, math.pi, 1.0, (12.0, 5.0))  # heading west, away from the edge
    assert v is not None and v.stops_inside and v.target_inside is False
    v = k.view(9.5, 5.0, 0.0, 0.0, None)  # stopped: the margin does not count (it may turn back)
    assert v is not None and v.stops_inside
    v = k.view(None, None, 0.0, 0.0, None)
    assert v is not None and not v.position_known and not v.inside


def test_no_area_gives_no_view_and_the_first_fix_is_the_start_point() -> None:
    k = make_keep_in()
    assert k.view(None, None, 0.0, 0.0, None) is None and k.start_m is None
    assert k.view(3.0, 4.0, 0.0, 0.0, None) is None and k.start_m == (3.0, 4.0)
    k.view(30.0, 4.0, 0.0, 0.0, None)
    assert k.start_m == (3.0, 4.0)


# ---------------------------------------------------------------- gate rule 5a
def driving(keep_in: KeepInView | None, **changes: object) -> GateInputs:
    base = GateInputs(estopped=False, armed=True, holder_present=True, holder_link_open=True,
                      heartbeat_age_s=0.1, manual_thrust=None, auto_thrust=AUTO, health=TRACKING,
                      keep_in=keep_in)
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


@pytest.mark.parametrize(("view", "match"), [
    (dataclasses.replace(INSIDE, inside=False), "the boat is outside the keep-in area: drive it back inside by hand"),
    (dataclasses.replace(INSIDE, stops_inside=False), r"would leave the keep-in area within its stopping distance \(1"),
    (dataclasses.replace(INSIDE, latched=True, target_inside=False), "while the target is outside the keep-in area"),
    (dataclasses.replace(INSIDE, latched=True, target_inside=None), "while the target has no position estimate"),
    (KeepInView(False, False, math.inf, None, position_known=False), "position is unknown"),
])
def test_rule5a_holds_at_zero_with_the_reason(view: KeepInView, match: str) -> None:
    d = gate(driving(view), LIMITS)
    assert d.thrust == Thrust.zero() and d.mode == "hold" and d.keep_in and not d.hold
    assert d.reason.startswith("keep-in: ") and re.search(match, d.reason), d.reason


def test_rule5a_lets_autonomy_drive_inside_and_resumes_with_the_target_back_inside() -> None:
    for view in (None, INSIDE, dataclasses.replace(INSIDE, latched=True)):
        d = gate(driving(view), LIMITS)
        assert (d.thrust, d.mode, d.keep_in) == (AUTO, "auto", False)
    # a latch without the target inside is the only thing it remembers
    assert gate(driving(dataclasses.replace(INSIDE, target_inside=False)), LIMITS).mode == "auto"


def test_rule5a_never_stops_manual_driving_back_inside_nor_wins_over_the_estop() -> None:
    outside = dataclasses.replace(INSIDE, inside=False, stops_inside=False)
    manual = Thrust(10.0, 10.0)
    d = gate(driving(outside, manual_thrust=manual), LIMITS)
    assert (d.thrust, d.mode, d.keep_in) == (manual, "manual", False)
    assert gate(driving(outside, estopped=True), LIMITS).mode == "estop"
    assert gate(driving(outside, armed=False), LIMITS).mode == "idle"


# ---------------------------------------------------------------- the supervisor's latch
class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def armed_supervisor(keep_in: KeepInSettings) -> tuple[Supervisor, Clock]:
    clock = Clock()
    sup = Supervisor(SafetySettings(keep_in=keep_in), clock=clock)
    sup.acquire_lease("op")
    sup.link_opened("op")
    sup.arm("op", target_selected=True, verdict="tracking")
    return sup, clock


def nav(x: float, u: float = 1.0) -> NavState:
    return NavState(t_s=0.0, psi_rad=0.0, u_m_s=u, x_m=x, y_m=5.0)


def test_the_supervisor_latches_a_keep_in_hold_until_the_target_is_back_inside() -> None:
    sup, clock = armed_supervisor(KeepInSettings(area=SQUARE, margin_m=1.0))
    mixer = Mixer.from_settings(Settings().vehicle.thrusters)
    inside = dataclasses.replace(TRACKING, target_xy_m=(5.0, 5.0))
    out = dataclasses.replace(TRACKING, target_xy_m=(15.0, 5.0))
    step = 0

    def run(n: NavState, health: TrackingHealth) -> str:
        nonlocal step
        step += 1
        clock.t = 0.02 * step
        sup.heartbeat("op")
        return sup.step(AUTO, health, mixer, n).mode

    assert run(nav(2.0), out) == "auto"  # inside and far from the edge: the target outside is no reason
    assert run(nav(8.5), out) == "hold" and sup.last_decision.keep_in  # would leave within its stop
    assert run(nav(8.6, u=0.0), out) == "hold"  # stopped, but latched while the target is outside
    assert "target is outside" in sup.snapshot().reason
    assert run(nav(8.6, u=0.0), inside) == "auto"  # back inside: following resumes
    texts = [t for _, t in sup.events]
    assert any(t.startswith("keep-in hold started: keep-in: the boat would leave") for t in texts)
    assert texts[-1] == "keep-in hold ended" and sup.holds == 0  # not a track hold


def test_only_the_lease_holder_changes_the_area_and_clearing_it_lets_autonomy_drive() -> None:
    sup, _ = armed_supervisor(KeepInSettings(max_distance_m=5.0))
    with pytest.raises(SupervisorError) as err:
        sup.set_keep_in("intruder", KeepInSettings())
    assert err.value.reason == "no_lease" and sup.keep_in[0].max_distance_m == 5.0
    sup.set_keep_in("op", KeepInSettings(area=SQUARE))
    area, _ = sup.keep_in
    assert area.rings and area.max_distance_m is None
    sup.set_keep_in("op", KeepInSettings())
    assert not sup.keep_in[0].active and sup.events[-1][1] == "keep-in area cleared by 'op'"


def test_from_settings_still_rejects_bad_limits() -> None:
    with pytest.raises(ConfigError):
        Supervisor.from_settings(SafetySettings(), min_n=1.0, max_n=5.0)
