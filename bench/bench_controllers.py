"""Median microseconds per ``Controller.step()`` for each registered controller (goal <= 50 us).

    python3 bench/bench_controllers.py [--steps 20000] [--block 1000]

Prints one JSON object. The states and setpoints are a realistic sweep (heading errors, speeds,
yaw rates) prepared beforehand, so only ``step()`` is timed, in blocks of ``--block`` calls;
the median is over blocks. The mixer is timed too, since the loop calls it after every step.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import time

import numpy as np

from usvdash.control import Mixer, available_controllers, make_controller
from usvdash.types import Setpoint, VehicleState


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--block", type=int, default=1000)
    args = p.parse_args()
    rng = np.random.default_rng(0)
    n = args.steps
    states = [VehicleState(psi_rad=float(a), u_m_s=float(u), r_rad_s=float(r))
              for a, u, r in zip(rng.uniform(-math.pi, math.pi, n), rng.uniform(0, 2, n),
                                 rng.uniform(-0.5, 0.5, n), strict=True)]
    setpoints = [Setpoint(float(a), float(u)) for a, u in
                 zip(rng.uniform(-math.pi, math.pi, n), rng.uniform(0, 2, n), strict=True)]
    result: dict[str, object] = {"python": platform.python_version(), "machine": platform.machine(),
                                 "steps": n, "block": args.block, "goal_us": 50.0}
    per: dict[str, float] = {}
    for name in available_controllers():
        ctrl = make_controller(name)
        for i in range(200):  # warm up
            ctrl.step(states[i], setpoints[i], 0.02)
        blocks = []
        for start in range(0, n, args.block):
            chunk = list(zip(states[start:start + args.block], setpoints[start:start + args.block],
                             strict=True))
            t0 = time.perf_counter()
            for st, sp in chunk:
                ctrl.step(st, sp, 0.02)
            blocks.append((time.perf_counter() - t0) / len(chunk) * 1e6)
        per[name] = round(statistics.median(blocks), 3)
    mixer = Mixer()
    wrenches = [make_controller("pid").step(s, sp, 0.02) for s, sp in zip(states, setpoints, strict=True)]
    t0 = time.perf_counter()
    for w in wrenches:
        mixer.mix(w)
    result["median_us_per_step"] = per
    result["mixer_us_per_mix"] = round((time.perf_counter() - t0) / n * 1e6, 3)
    result["all_within_goal"] = all(v <= 50.0 for v in per.values())
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
