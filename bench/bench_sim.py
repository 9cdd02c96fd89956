"""Simulator speed on one core: render time per 640x480 frame, and the dynamics' real-time factor.

Prints one JSON object. Goals (issue 2): median render <= 10 ms per 640x480 frame; real-time
factor of ``World.step`` without rendering >= 200x. Wall-clock medians on a shared machine
include other people's load, so the process CPU time per frame is printed beside them.

    python3 bench/bench_sim.py [--frames 150] [--preset moderate]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402

from usvdash.config import SimSettings  # noqa: E402
from usvdash.sim import World, apply_preset  # noqa: E402
from usvdash.sim.pursuit import pursuit  # noqa: E402


def bench_render(preset: str, frames: int, width: int, height: int) -> dict[str, float]:
    s = apply_preset(SimSettings(), preset)
    s = s.model_copy(update={"camera": s.camera.model_copy(update={"width_px": width, "height_px": height})})
    world = World(s, seed=1)
    world.render()  # builds the tables
    wall, cpu = [], []
    for _ in range(frames):
        world.step(pursuit(world.usv, world.target, world.hull), 1 / 30)
        t0, c0 = time.perf_counter(), time.process_time()
        world.render()
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return {"median_ms": round(statistics.median(wall), 2), "p90_ms": round(sorted(wall)[int(0.9 * len(wall))], 2),
            "median_cpu_ms": round(statistics.median(cpu), 2)}


def bench_dynamics(sim_s: float) -> dict[str, float]:
    world = World(apply_preset(SimSettings(), "storm"), seed=1)
    t0, c0 = time.perf_counter(), time.process_time()
    steps = int(sim_s / 0.1)
    for _ in range(steps):
        world.step(pursuit(world.usv, world.target, world.hull), 0.1)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"sim_s": sim_s, "dt_s": world.settings.dt_s, "real_time_factor": round(sim_s / wall, 1),
            "real_time_factor_cpu": round(sim_s / cpu, 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=150)
    p.add_argument("--preset", default="moderate")
    p.add_argument("--dynamics-s", type=float, default=120.0)
    args = p.parse_args()
    cv2.setNumThreads(1)
    out = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared), python {platform.python_version()}, "
                   f"opencv {cv2.__version__}, cv2 threads {cv2.getNumThreads()}",
        "render_640x480": {"preset": args.preset, "frames": args.frames,
                           **bench_render(args.preset, args.frames, 640, 480), "goal_ms": 10.0},
        "render_640x480_storm": bench_render("storm", args.frames, 640, 480),
        "render_1280x720": bench_render(args.preset, max(20, args.frames // 3), 1280, 720),
        "dynamics": {**bench_dynamics(args.dynamics_s), "goal_real_time_factor": 200.0},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
