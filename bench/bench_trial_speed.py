"""Trial speed: simulated seconds per wall second, with the split per stage (cProfile).

    python3 bench/bench_trial_speed.py [--duration-s 20] [--tracker oracle --tracker nanotrack]

Prints one JSON object: per tracker, the speed (simulated s / wall s) of one closed-loop run
(triangle, storm, lqr) and the split of the profiled run's wall time per stage, from the profile's
cumulative times of each stage's entry point: ``render`` (the camera image), ``tracker`` (its
update), ``encode`` (JPEG, only when frames are published or recorded), ``world`` (the
simulator's integration), ``control`` (the control period less the world step it calls) and
``other`` (the rest: guidance, loss verdict, supervisor, the runner's bookkeeping), with each
stage's share. The profile slows the run; the speed is measured on a separate run without it, on the wall clock
and on the process's CPU time (all its threads: what a quiet machine with as many cores would give;
on a busy shared machine the wall-clock figure mostly measures the others' load).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import time

from usvdash.config import Settings
from usvdash.trials.runner import run_one
from usvdash.trials.scenarios import TrialSpec

STAGES = {
    "render": (("render.py", "render"),),
    "tracker": (("switching.py", "update"),),
    "encode": (("encode.py", "encode_jpeg"), ("encode.py", "encode_video_message")),
    "world": (("world.py", "step"),),
    "control_once": (("loop/core.py", "control_once"),),
    "total": (("runner.py", "run_one"),),
}


def stage_split(stats: pstats.Stats) -> dict[str, float]:
    """Seconds per stage (module docstring) and ``*_pct`` shares of the total."""
    cum = {name: 0.0 for name in STAGES}
    for (filename, _line, func), (_cc, _nc, _tt, ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        for name, entries in STAGES.items():
            if any(filename.endswith(f) and func == fn for f, fn in entries):
                cum[name] += ct
    total = cum["total"]
    out = {"render": cum["render"], "tracker": cum["tracker"], "encode": cum["encode"],
           "control": max(0.0, cum["control_once"] - cum["world"]), "world": cum["world"]}
    out["other"] = max(0.0, total - sum(out.values()))
    split = {k: round(v, 3) for k, v in out.items()}
    split.update({f"{k}_pct": round(100.0 * v / total, 1) if total else 0.0 for k, v in out.items()})
    split["total"] = round(total, 3)
    return split


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--tracker", action="append", default=None)
    args = p.parse_args()
    result: dict[str, object] = {"duration_s": args.duration_s}
    for tracker in args.tracker or ["oracle", "nanotrack"]:
        spec = TrialSpec("triangle", "storm", "lqr", tracker, 0, args.duration_s)
        t0, c0 = time.perf_counter(), time.process_time()
        run_one(spec, Settings())
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        prof = cProfile.Profile()
        prof.enable()
        run_one(spec, Settings())
        prof.disable()
        result[tracker] = {"sim_s_per_wall_s": round(args.duration_s / wall, 2),
                           "wall_s": round(wall, 2),
                           "sim_s_per_cpu_s": round(args.duration_s / cpu, 2),
                           "cpu_s": round(cpu, 2),
                           "profiled_stage_s": stage_split(pstats.Stats(prof))}
    result["machine"] = {"cpus": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)}
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
