"""Cost of one planar LiDAR sweep (720 beams) against ~20 shapes, and of World.scan() in a scene.

Prints JSON: the median and 90th percentile per sweep in ms, the machine's CPU count and load.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time

import numpy as np

from usvdash.config import LidarSettings, SimSettings
from usvdash.sim import World
from usvdash.sim.scan import Scanner, Shapes, polygon_segments, rectangle_corners


def _time(fn: object, n: int) -> tuple[float, float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        out.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(out)), float(np.percentile(out, 90))


def main() -> None:
    rng = np.random.default_rng(0)
    circles = [(float(rng.uniform(-25, 25)), float(rng.uniform(-25, 25)), 0.4) for _ in range(8)]
    rects = [polygon_segments(rectangle_corners(float(rng.uniform(-25, 25)), float(rng.uniform(-25, 25)),
                                                float(rng.uniform(-math.pi, math.pi)), 4.0, 1.6)) for _ in range(12)]
    shapes = Shapes.build(circles, rects)
    scanner = Scanner(LidarSettings(), np.random.default_rng(1))
    med, p90 = _time(lambda: scanner.sweep(0.0, 0.0, 0.3, 0.0, shapes, 1.0), 300)
    world = World(SimSettings(target={"scenario": "slalom", "distractors": 4}))

    def world_sweep() -> None:
        world._scan_last = None  # force a new sweep
        world.scan()

    wmed, wp90 = _time(world_sweep, 300)
    print(json.dumps({
        "bench": "scan", "beams": 720, "shapes": len(circles) + len(rects),
        "sweep_ms_median": round(med, 3), "sweep_ms_p90": round(p90, 3),
        "world_scan_ms_median": round(wmed, 3), "world_scan_ms_p90": round(wp90, 3),
        "machine": platform.machine(), "cpus": os.cpu_count(), "load_1m": os.getloadavg()[0],
    }))


if __name__ == "__main__":
    main()
