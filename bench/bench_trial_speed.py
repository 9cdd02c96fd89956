"""Trial speed: simulated seconds per wall second, with the split per stage (cProfile).

    python3 bench/bench_trial_speed.py [--duration-s 20] [--tracker oracle --tracker nanotrack]

Prints one JSON object: per tracker, the speed (simulated s / wall s) of one closed-loop run
(triangle, storm, lqr) and the wall seconds spent in each stage, from the profile's cumulative
times of the stage's entry points (render, tracker update, world integration, control, perception).
The profile slows the run; the speed is measured on a separate run without it.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time

from usvdash.config import Settings
from usvdash.trials.runner import run_one
from usvdash.trials.scenarios import TrialSpec

STAGES = {
    "render": ("render.py", "render"),
    "tracker_update": ("switching.py", "update"),
    "world_step": ("world.py", "step"),
    "control_once": ("live.py", "control_once"),
    "perceive_once": ("live.py", "perceive_once"),
    "ground_truth_box": ("world.py", "ground_truth_box"),
}


def stage_split(stats: pstats.Stats) -> dict[str, float]:
    out = {name: 0.0 for name in STAGES}
    for (filename, _line, func), (_cc, _nc, _tt, ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        for name, (file_end, fn) in STAGES.items():
            if filename.endswith(file_end) and func == fn:
                out[name] += ct
    return {k: round(v, 3) for k, v in out.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--tracker", action="append", default=None)
    args = p.parse_args()
    result: dict[str, object] = {"duration_s": args.duration_s}
    for tracker in args.tracker or ["oracle", "nanotrack"]:
        spec = TrialSpec("triangle", "storm", "lqr", tracker, 0, args.duration_s)
        t0 = time.perf_counter()
        run_one(spec, Settings())
        wall = time.perf_counter() - t0
        prof = cProfile.Profile()
        prof.enable()
        run_one(spec, Settings())
        prof.disable()
        result[tracker] = {"sim_s_per_wall_s": round(args.duration_s / wall, 2),
                           "wall_s": round(wall, 2),
                           "profiled_stage_s": stage_split(pstats.Stats(prof))}
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
