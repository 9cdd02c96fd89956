"""The detour planner (``avoidance.detour``) on hand-made returns: a pier, a wall, open water.

A pier between us and the target is a dead end for the velocity-obstacle law (it looks a few
seconds ahead on straight lines); the planner's way goes round the pier's end and keeps the reach
(our radius plus the clearance) from every return.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.unit.avoidance_world import Boat, Circle, Wall, World
from usvdash.config import AvoidanceSettings
from usvdash.pipeline.avoidance import Avoidance, TargetFix
from usvdash.pipeline.avoidance.detour import DetourParams, line_blocked, plan
from usvdash.types import Setpoint

P = DetourParams()
S = AvoidanceSettings()


def _pier(x_m: float, y0_m: float, y1_m: float) -> np.ndarray:
    """The returns a LiDAR west of a north-running pier sees: its west face and its south end."""
    ys = np.arange(y0_m, y1_m, 0.1)
    face = np.column_stack((np.full_like(ys, x_m), ys))
    xs = np.arange(x_m, x_m + 2.0, 0.1)
    end = np.column_stack((xs, np.full_like(xs, y0_m)))
    return np.vstack((face, end))


def _min_gap_m(path_xy: np.ndarray, pts: np.ndarray) -> float:
    """The path's closest approach to the returns, densified to 0.1 m steps."""
    dense = [path_xy[0]]
    for a, b in zip(path_xy[:-1], path_xy[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / 0.1)))
        dense.extend(a + (b - a) * k / n for k in range(1, n + 1))
    d = np.asarray(dense)
    return float(np.min(np.hypot(d[:, None, 0] - pts[None, :, 0], d[:, None, 1] - pts[None, :, 1])))


def test_a_pier_between_us_and_the_target_is_gone_round_by_its_end() -> None:
    pts = _pier(3.0, 0.5, 30.0)  # from 3 m west of the face, the pier's end 0.5 m to port
    goal = (11.0, 11.0)  # the target north-east, beyond the pier
    assert line_blocked(pts, goal, P.reach_m, P.goal_radius_m)
    d = plan(pts, goal, P)
    assert d is not None
    # the way leaves the pier to port: south of its end, then east of it, then north to the target
    assert d.path_xy[:, 1].min() < 0.5 - P.reach_m
    assert d.path_xy[-1, 0] > 5.0 + P.reach_m - P.cell_m
    assert math.hypot(d.path_xy[-1, 0] - goal[0], d.path_xy[-1, 1] - goal[1]) <= P.goal_radius_m + P.cell_m
    assert -math.pi / 2 - 0.3 <= d.heading_rad <= 0.0  # first south-east-ish, not at the target (45 deg)
    assert d.length_m > d.direct_m + P.detour_m
    # the cells it crosses keep the reach (less half a cell's diagonal) from every return
    assert _min_gap_m(d.path_xy[1:], pts) >= P.reach_m - P.cell_m * math.sqrt(2) / 2


def test_the_detour_leaves_from_inside_the_reach() -> None:
    pts = _pier(1.5, -0.5, 30.0)  # in the corner: the pier's face 1.5 m off, inside the reach
    d = plan(pts, (9.0, 11.0), P)
    assert d is not None
    assert _min_gap_m(d.path_xy[len(d.path_xy) // 3:], pts) >= P.reach_m - P.cell_m


def test_open_water_and_a_return_beside_the_target_need_no_detour() -> None:
    assert plan(np.zeros((0, 2)), (15.0, 2.0), P) is None
    assert not line_blocked(np.zeros((0, 2)), (15.0, 2.0), P.reach_m, P.goal_radius_m)
    beside = np.array([[15.0, 2.0 + 1.5]])  # a buoy next to the target itself
    assert not line_blocked(beside, (15.0, 2.0), P.reach_m, P.goal_radius_m)
    off_line = np.array([[6.0, 5.0]])  # 5 m off the line: not in the way
    assert not line_blocked(off_line, (15.0, 0.0), P.reach_m, P.goal_radius_m)
    assert line_blocked(np.array([[6.0, 2.0]]), (15.0, 0.0), P.reach_m, P.goal_radius_m)


def test_a_wall_with_no_way_round_gives_no_plan() -> None:
    ys = np.arange(-60.0, 60.0, 0.2)
    wall = np.column_stack((np.full_like(ys, 6.0), ys))  # wider than the grid
    assert line_blocked(wall, (15.0, 0.0), P.reach_m, P.goal_radius_m)
    assert plan(wall, (15.0, 0.0), P) is None


def test_a_gap_narrower_than_the_reach_is_not_a_way() -> None:
    """Two moored hulls 3 m apart (the target fits, we with 2 x 2.85 m do not): round the outside."""
    xs = np.arange(8.0, 13.0, 0.1)
    hulls = np.vstack([np.column_stack((xs, np.full_like(xs, y))) for y in (1.5, -1.5)])
    d = plan(hulls, (20.0, 0.0), P)
    assert d is not None
    assert np.abs(d.path_xy[:, 1]).max() > 1.5 + P.reach_m - P.cell_m
    assert _min_gap_m(d.path_xy, hulls) >= P.reach_m - P.cell_m * math.sqrt(2) / 2


@pytest.mark.parametrize("goal", [(80.0, 0.0), (0.0, -120.0)])
def test_a_target_beyond_the_grid_is_headed_for_by_its_edge(goal: tuple[float, float]) -> None:
    ys = np.arange(-6.0, 6.0, 0.1)
    across = (np.column_stack((np.full_like(ys, 10.0), ys)) if goal[1] == 0.0
              else np.column_stack((ys, np.full_like(ys, -10.0))))
    d = plan(across, goal, P)
    assert d is not None
    # it ends on the grid's edge, as near the target as the edge comes (plus the goal radius)
    end = d.path_xy[-1]
    edge_to_goal_m = math.hypot(*goal) - 0.5 * P.max_span_m
    assert math.hypot(end[0] - goal[0], end[1] - goal[1]) <= edge_to_goal_m + P.goal_radius_m + P.cell_m
    assert d.length_m > math.hypot(*end)  # round the wall, not through it


def _pier_roll_out(detour: bool) -> tuple[Boat, float, bool]:
    """A kinematic boat asked to go straight at a target beyond a pier (its end 1.5 m to port);
    returns the boat after 40 s, its least clearance and whether a blind detour was flagged."""
    world = World(walls=[Wall(5.0, 1.5, 5.0, 40.0), Wall(5.0, 1.5, 7.0, 1.5), Wall(7.0, 1.5, 7.0, 40.0)],
                  circles=[Circle(12.0, 10.0, 0.5)])
    av = Avoidance(AvoidanceSettings(detour=detour))
    boat = Boat(psi_rad=math.atan2(10.0, 12.0))
    least, blind = math.inf, False
    for k in range(400):
        t = 0.1 * k
        dx, dy = 12.0 - boat.x_m, 10.0 - boat.y_m
        bearing = math.remainder(math.atan2(dy, dx) - boat.psi_rad, 2 * math.pi)
        fix = TargetFix(math.hypot(dx, dy), bearing)
        dec = av.update(world.nav(boat.x_m, boat.y_m, boat.psi_rad, boat.u_m_s, t),
                        Setpoint(math.atan2(dy, dx), 1.5 if math.hypot(dx, dy) > 8.0 else 0.0), fix, t)
        assert dec.setpoint is not None
        boat.step(dec.setpoint.psi_rad, dec.setpoint.u_m_s, 0.1)
        least = min(least, world.min_clearance_m(boat.x_m, boat.y_m) - S.own_radius_m)
        blind |= av.detour_fix is not None
    return boat, least, blind


def test_the_avoidance_layer_takes_the_way_round_the_pier_and_flags_the_blind_part() -> None:
    boat, least, blind = _pier_roll_out(detour=True)
    assert boat.x_m > 7.0 + S.own_radius_m  # round the end, east of the pier
    assert least >= S.clearance_m
    assert blind  # rounding the end turned the bow well off the target
    # the law alone waits in the corner the pier makes (so the test can fail)
    stuck, least_alone, blind_alone = _pier_roll_out(detour=False)
    assert stuck.x_m < 5.0 and least_alone >= S.clearance_m and not blind_alone
