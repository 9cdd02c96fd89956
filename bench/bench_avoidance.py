"""Cost of the avoidance layer per scan (720 beams) and of one obstacle-tracker cycle with 10 tracks.

Prints JSON: median and 90th percentile in ms of
- ``scan``: segmentation + target association + the velocity-obstacle law on one 720-beam scan
  (``dense``: a harbour-like scan, walls and boats all round within reach, every beam a return;
  ``sim``: a scan of the simulator's ``gap`` scene from the start);
- ``tracker``: one ``ObstacleTracker.step`` with 10 confirmed tracks (predict, Mahalanobis costs,
  assignment, update);
- ``update``: the whole ``Avoidance.update`` (all of the above) on the dense scan;
- ``detour``: one ``detour.plan`` round the simulator's ``pier`` (its scan from the corner west of the
  pier end, the target beyond it), the grid and Dijkstra;
with the machine, its CPU count and the 1-minute load.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from usvdash.config import AvoidanceSettings, SimSettings, TargetSettings
from usvdash.pipeline.avoidance import Avoidance, TargetFix
from usvdash.pipeline.avoidance.association import target_cluster
from usvdash.pipeline.avoidance.detour import DetourParams, plan
from usvdash.pipeline.avoidance.law import LawParams, VelocityObstacleLaw
from usvdash.pipeline.avoidance.segment import segment
from usvdash.pipeline.avoidance.tracks import ObstacleTracker, to_world
from usvdash.sim import World
from usvdash.sim.scan import Scanner
from usvdash.types import LaserScan, NavState, Setpoint


def _time(fn: Callable[[], object], n: int) -> tuple[float, float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return round(float(np.median(out)), 3), round(float(np.percentile(out, 90)), 3)


def dense_scan() -> LaserScan:
    """Every beam a return 4-12 m off: a quay, moored boats, a pier all round."""
    rng = np.random.default_rng(0)
    a = -math.pi + 2 * math.pi / 720 * np.arange(720)
    r = 8.0 + 3.0 * np.sin(3 * a) + rng.normal(0, 0.05, 720)
    r[300:330] = 6.0  # a boat ahead-left
    return LaserScan(0.0, -math.pi, 2 * math.pi / 720, r.astype(np.float32), 0.05, 30.0)


def scan_step(scan: LaserScan, law: VelocityObstacleLaw, s: AvoidanceSettings) -> None:
    cl = segment(scan, s.segment_gap_m, s.segment_gap_ratio)
    j = target_cluster(cl, TargetFix(6.0, 0.3), s.target_gate_rad, s.target_gate_m)
    pts = to_world(cl.points, 0.0, 0.0, 0.2)
    keep = cl.label != j if j is not None else np.ones(len(pts), bool)
    law.choose(0.2, 1.5, 0.5, 1.5, pts[keep], [], pts[~keep], (0.0, 0.0), 0.5)


def main() -> None:
    s = AvoidanceSettings()
    law = VelocityObstacleLaw(LawParams(clearance_m=s.clearance_m, own_radius_m=s.own_radius_m))
    dense = dense_scan()
    world = World(SimSettings(target=TargetSettings(scenario="gap")))
    sim = world.scan()
    d_med, d_p90 = _time(lambda: scan_step(dense, law, s), 300)
    s_med, s_p90 = _time(lambda: scan_step(sim, law, s), 300)

    rng = np.random.default_rng(1)
    tracker = ObstacleTracker()
    pos = rng.uniform(-20, 20, (10, 2))
    vel = rng.uniform(-1.5, 1.5, (10, 2))
    radii = np.full(10, 1.0)
    for k in range(10):
        tracker.step(0.1 * k, pos + vel * 0.1 * k, radii)
    assert len(tracker.confirmed()) == 10
    clock = {"k": 10}

    def cycle() -> None:
        t = 0.1 * clock["k"]
        tracker.step(t, pos + vel * t + rng.normal(0, 0.05, (10, 2)), radii)
        clock["k"] += 1

    t_med, t_p90 = _time(cycle, 300)
    av = Avoidance(s)
    nav = NavState(t_s=0.0, psi_rad=0.2, u_m_s=1.5, x_m=0.0, y_m=0.0, scan=dense)
    counter = {"t": 0.0}

    def full() -> None:
        counter["t"] += 0.1
        t = counter["t"]
        av.update(NavState(t_s=t, psi_rad=0.2, u_m_s=1.5, x_m=0.0, y_m=0.0,
                           scan=LaserScan(t, dense.angle_min_rad, dense.angle_step_rad, dense.ranges_m,
                                          0.05, 30.0)), Setpoint(0.5, 1.5), TargetFix(6.0, 0.3), t)

    del nav
    u_med, u_p90 = _time(full, 200)
    pier = World(SimSettings(target=TargetSettings(scenario="pier")))
    x_end = pier.settings.target.start_distance_m + 20.0  # the pier's end (scenes._pier)
    scanner = Scanner(pier.settings.lidar, np.random.default_rng(2))
    corner = scanner.sweep(x_end - 4.0, 0.5, 1.0, 0.0, pier.shapes(), 0.0)  # west of the end, facing the target
    cl = segment(corner, s.segment_gap_m, s.segment_gap_ratio)
    pier_pts = to_world(cl.points, 0.0, 0.0, 1.0)
    params = DetourParams(reach_m=s.own_radius_m + s.clearance_m, margin_m=s.margin_m,
                          goal_radius_m=s.own_radius_m + s.clearance_m + 1.0)
    goal = (11.0, 11.0)
    assert plan(pier_pts, goal, params) is not None
    p_med, p_p90 = _time(lambda: plan(pier_pts, goal, params), 200)
    n_cand = 1 + (s.n_headings + 1) * s.n_speeds + 4
    print(json.dumps({
        "bench": "avoidance", "beams": 720, "candidates": n_cand,
        "scan_dense_ms_median": d_med, "scan_dense_ms_p90": d_p90,
        "scan_sim_gap_ms_median": s_med, "scan_sim_gap_ms_p90": s_p90,
        "tracker_10_tracks_ms_median": t_med, "tracker_10_tracks_ms_p90": t_p90,
        "update_dense_ms_median": u_med, "update_dense_ms_p90": u_p90,
        "detour_pier_ms_median": p_med, "detour_pier_ms_p90": p_p90, "detour_pier_returns": len(pier_pts),
        "machine": platform.machine(), "cpus": os.cpu_count(), "load_1m": os.getloadavg()[0],
    }))


if __name__ == "__main__":
    main()
