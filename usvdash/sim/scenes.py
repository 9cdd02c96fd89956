"""Scenarios with obstacles and other vessels: where the target goes and what stands in the way.

The USV starts at the origin heading east with the target ``start_distance_m`` ahead, going east
at ``speed_m_s``. A follower that only follows sits ``NOMINAL_STANDOFF_M`` behind it on the same
line, at ``x_n(t) = start_distance_m - NOMINAL_STANDOFF_M + speed_m_s t``; every scene is laid out
against that nominal path, so that following without avoiding comes within the clearance
(``NOMINAL_CLEARANCE_M``) of something while the target itself gets through.

Obstacle family (static): ``gap`` (two moored boats, a gap the target fits but the USV cannot with
its clearance), ``slalom`` (buoys just off the target's line), ``pier`` (the target rounds a pier
end close in). Encounter family (one vessel on a straight course that does not give way; the
USV's role under COLREG rules 13-17 in ``expected_rule``): ``crossing-starboard`` (give way),
``crossing-port`` (stand on), ``head-on``, ``overtaking`` (the USV overtakes a slower vessel that
converges a little from port),
``overtaken`` (a faster vessel comes up from the starboard quarter on a converging course).
Safety family: ``keep-in`` (the target runs out through the east edge of a keep-in area, turns and
comes back inside ahead of the USV; the scene brings the area, ``keep_in_area``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from usvdash.config import (
    ENCOUNTER_SCENARIOS,
    KEEP_IN_EDGE_AHEAD_M,
    OBSTACLE_SCENARIOS,
    SAFETY_SCENARIOS,
    BuoyObstacle,
    ColregRule,
    MooredObstacle,
    ObstacleSettings,
    PolylineObstacle,
    TargetSettings,
    VesselSettings,
    expected_rule,
    scenario_keep_in_area,
)

NOMINAL_STANDOFF_M = 8.0
"""Where a plain follower sits behind the target (the default ``pipeline.guidance.standoff_m``)."""
NOMINAL_CLEARANCE_M = 2.0
"""The default avoidance clearance (hull to hull) the scenes are built to violate without avoiding."""
ENCOUNTER_T_S = 25.0
"""When the encounter vessel meets the nominal follower."""


@dataclass(frozen=True)
class Scene:
    """What a scenario adds to the sea: a target path (``waypoints``; empty: straight east),
    static obstacles, vessels, and the USV's COLREG role against the (single) vessel."""

    waypoints_m: tuple[tuple[float, float], ...] = ()
    obstacles: tuple[ObstacleSettings, ...] = ()
    vessels: tuple[VesselSettings, ...] = ()
    rule: ColregRule | None = None
    keep_in_area: dict[str, Any] | None = None
    """A GeoJSON keep-in polygon (local metres) the scenario needs; None: none."""


def nominal_x_m(t: TargetSettings, t_s: float) -> float:
    """The nominal follower's x at ``t_s`` (it stays on y = 0)."""
    return t.start_distance_m - NOMINAL_STANDOFF_M + t.speed_m_s * t_s


def _gap(t: TargetSettings) -> Scene:
    # Hull-to-hull gap 3 m: the target (beam 0.9 m) passes, a USV needs beam + 2 x 2 m.
    x = t.start_distance_m + 18.0
    half_gap, beam = 1.5, 1.6
    return Scene(obstacles=(
        MooredObstacle(x_m=x, y_m=half_gap + beam / 2, psi_rad=0.0, length_m=5.0, beam_m=beam),
        MooredObstacle(x_m=x, y_m=-(half_gap + beam / 2), psi_rad=math.pi, length_m=5.0, beam_m=beam),
    ))


def _slalom(t: TargetSettings) -> Scene:
    x0 = t.start_distance_m + 12.0
    return Scene(obstacles=tuple(
        BuoyObstacle(x_m=x0 + 10.0 * i, y_m=1.4 * (1 if i % 2 == 0 else -1), radius_m=0.4) for i in range(4)
    ))


def _pier(t: TargetSettings) -> Scene:
    # A pier 2 m wide running north from y = 1.5 m; the target passes 1.5 m off its end and turns
    # north-east along it: a follower cutting the corner would hit the pier end.
    x_end = t.start_distance_m + 20.0
    pier = PolylineObstacle(points_m=[(x_end, 1.5), (x_end, 40.0)], width_m=2.0, height_m=1.0)
    turn_x = x_end + 3.0
    return Scene(
        waypoints_m=((turn_x, 0.0), (turn_x + 4.0, 12.0), (turn_x + 80.0, 240.0)),
        obstacles=(pier,),
    )


def _crossing(t: TargetSettings, side: int) -> Scene:
    """A vessel on a collision course with the nominal follower, from starboard (-1) or port (+1)."""
    speed = 1.2
    x_meet = nominal_x_m(t, ENCOUNTER_T_S)
    y0 = side * speed * ENCOUNTER_T_S
    vessel = VesselSettings(x_m=x_meet, y_m=y0, psi_rad=-side * math.pi / 2, speed_m_s=speed)
    return Scene(vessels=(vessel,), rule="crossing-give-way" if side < 0 else "crossing-stand-on")


def _head_on(t: TargetSettings) -> Scene:
    speed = 1.0
    x0 = nominal_x_m(t, ENCOUNTER_T_S) + speed * ENCOUNTER_T_S
    # 1.8 m to port of the target's line: the target (and the USV) pass it port to port only if
    # the USV alters to starboard; straight on, the hulls pass well inside the clearance.
    return Scene(vessels=(VesselSettings(x_m=x0, y_m=1.8, psi_rad=math.pi, speed_m_s=speed, beam_m=1.4),),
                 rule="head-on")


OVERTAKING_ABEAM_M = 2.6
"""How far to port of the nominal follower's line the slow vessel is when the follower draws level."""
OVERTAKING_TARGET_ABEAM_M = 5.0
"""...and of the target's line when the target, a stand-off ahead, draws level with it."""
OVERTAKING_T_S = 40.0
"""When the nominal follower draws level with the slow vessel (the target about 13 s in)."""


def _overtaking(t: TargetSettings) -> Scene:
    """A slow vessel ahead, its course converging a little with ours from port: the target passes it
    ``OVERTAKING_TARGET_ABEAM_M`` off, the nominal follower ``OVERTAKING_ABEAM_M`` off (hull to hull within the
    clearance), so the USV overtakes it (rule 13) and keeps out of its way.

    A vessel that the target passes within the avoidance layer's 2 m join distance is taken for a
    piece of the target (the scene before: a parallel course 1.6 m off, joined for the whole
    overtake; its rule was named, in 6 of 9 runs, only by a new track's velocity error)."""
    vx = 0.5 * t.speed_m_s / 0.8
    lag_s = NOMINAL_STANDOFF_M / (t.speed_m_s - vx)  # the follower draws level this long after the target
    vy = -(OVERTAKING_TARGET_ABEAM_M - OVERTAKING_ABEAM_M) / lag_s
    x0 = nominal_x_m(t, OVERTAKING_T_S) - vx * OVERTAKING_T_S
    y0 = OVERTAKING_ABEAM_M - vy * OVERTAKING_T_S
    return Scene(vessels=(VesselSettings(x_m=x0, y_m=y0, psi_rad=math.atan2(vy, vx), speed_m_s=math.hypot(vx, vy),
                                         beam_m=1.2),), rule="overtaking")


OVERTAKEN_BEARING_RAD = -math.radians(123.75)
"""Where the overtaker comes up from, off the nominal follower's bow: the starboard quarter, half
way between the rule-13 sector's edge (112.5 deg) and the edge of the LiDAR's view (135 deg)."""
OVERTAKEN_T_S = 45.0
"""When the overtaker meets the nominal follower: it comes within the LiDAR's 30 m about 24 s
before, once the USV has caught up with its station behind the target."""


def _overtaken(t: TargetSettings) -> Scene:
    """A faster vessel comes up from the starboard quarter on a course converging with ours and does
    not keep out of the way (it would run the nominal follower down): the USV stands on (rule 17a)
    and acts only when the clearance would be breached (17b).

    On a collision course the bearing stays put, so the vessel is in the scanner's view, abaft the
    beam, all the way in. Its velocity ``v`` is the follower's plus a relative velocity pointing
    from its start at the follower: ``v = (u_t, 0) - k (cos b, sin b)``, ``|v| = speed``, so
    ``k = u_t cos b + sqrt(speed^2 - u_t^2 sin^2 b)``. (A vessel straight up our wake, the scene
    before, is unseen by a 270 deg scanner until about 1.6 m behind: ``test_sim_scenes``.)
    """
    speed, b, u_t = t.speed_m_s + 1.0, OVERTAKEN_BEARING_RAD, t.speed_m_s
    k = u_t * math.cos(b) + math.sqrt(speed**2 - (u_t * math.sin(b)) ** 2)
    vx, vy = u_t - k * math.cos(b), -k * math.sin(b)
    x_meet = nominal_x_m(t, OVERTAKEN_T_S)
    vessel = VesselSettings(x_m=x_meet - vx * OVERTAKEN_T_S, y_m=-vy * OVERTAKEN_T_S, psi_rad=math.atan2(vy, vx),
                            speed_m_s=speed, beam_m=1.2)
    return Scene(vessels=(vessel,), rule="overtaken")


def _keep_in(t: TargetSettings) -> Scene:
    """The target runs east out of the area (its edge ``KEEP_IN_EDGE_AHEAD_M`` past the target's start),
    12 m beyond, turns and comes back in 3 m north of its way out (ahead of a USV held before the edge,
    in the camera's view), then leaves north-west, inside: the USV holds, then follows again."""
    x_edge = t.start_distance_m + KEEP_IN_EDGE_AHEAD_M
    return Scene(
        waypoints_m=((x_edge + 12.0, 0.0), (x_edge + 12.0, 2.5), (x_edge, 2.5), (x_edge - 10.0, 14.0),
                     (x_edge - 40.0, 20.0)),
        keep_in_area=scenario_keep_in_area(t),
    )


SCENES: dict[str, Callable[[TargetSettings], Scene]] = {
    "gap": _gap,
    "slalom": _slalom,
    "pier": _pier,
    "crossing-starboard": lambda t: _crossing(t, -1),
    "crossing-port": lambda t: _crossing(t, +1),
    "head-on": _head_on,
    "overtaking": _overtaking,
    "overtaken": _overtaken,
    "keep-in": _keep_in,
}
assert set(SCENES) == {*OBSTACLE_SCENARIOS, *ENCOUNTER_SCENARIOS, *SAFETY_SCENARIOS}
__all__ = ["ENCOUNTER_SCENARIOS", "OBSTACLE_SCENARIOS", "SAFETY_SCENARIOS", "SCENES", "ColregRule", "Scene",
           "expected_rule", "nominal_x_m", "scene"]


def scene(t: TargetSettings) -> Scene:
    """The scene of ``t.scenario`` (empty for the plain target paths)."""
    make = SCENES.get(t.scenario)
    return make(t) if make is not None else Scene()
