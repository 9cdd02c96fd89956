"""Follow a boat against ``usvdash fake-autopilot``, through real links only; print JSON figures.

The dashboard's loop (``usvdash.live.LiveLoop``, mjpeg source, mavlink navigation, mavlink
actuator in guided mode) runs in this process on the wall clock; the fake boat runs in a child
process. A scripted operator picks the boat from the fake's ground truth, holds the lease and
arms; after ``--duration-s`` the figures come from the fake's own log (``follow_figures``):
target in view (% of samples after arming) and RMS range error after the 20 s approach.

    python bench/fake_autopilot_follow.py --loss 0.2 --latency-ms 100 --duration-s 90
"""

from __future__ import annotations

import argparse
import json
import math
import threading
import time
from typing import Any

from usvdash.config import load_settings
from usvdash.control.supervisor import SupervisorError
from usvdash.fakeap.client import follow_figures, spawn
from usvdash.live import LiveLoop
from usvdash.types import Box


def finite(figures: dict[str, Any]) -> dict[str, Any]:
    """``None`` for a figure with no value (NaN: a run too short to lock), so the output is strict JSON."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in figures.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="triangle")
    p.add_argument("--sea", default="calm")
    p.add_argument("--loss", type=float, default=0.0)
    p.add_argument("--latency-ms", type=float, default=0.0)
    p.add_argument("--duration-s", type=float, default=90.0)
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--tracker", default="nanotrack")
    p.add_argument("--controller", default="lqr")
    p.add_argument("--series", action="store_true", help="also print range and mode at 1 Hz")
    p.add_argument("--max-frame-age-s", type=float, default=0.5,
                   help="safety.max_frame_age_s (the supervisor's default 0.5 s)")
    a = p.parse_args()
    with spawn(["--scenario", a.scenario, "--sea", a.sea, "--width", "320", "--height", "240",
                "--fps", "15", "--loss", str(a.loss), "--latency-ms", str(a.latency_ms),
                "--seed", str(a.seed)]) as fake:
        settings = load_settings(**{
            "pipeline.source": "mjpeg", "pipeline.source_params": {"url": fake.mjpeg},
            "pipeline.nav": "mavlink", "pipeline.nav_params": {"connection": fake.mavlink},
            "pipeline.tracker": a.tracker, "control.controller": a.controller,
            "control.actuator": "mavlink",
            "control.actuator_params": {"connection": fake.mavlink, "mode": "guided"},
            "control.rate_hz": 20.0, "safety.max_frame_age_s": a.max_frame_age_s,
        })
        loop = LiveLoop(settings, publish=False)
        loop.start()
        stop = threading.Event()

        def operator() -> None:
            while not stop.wait(0.05):
                loop.heartbeat("bench")

        loop.control_link_opened("bench")
        loop.acquire_lease("bench")
        beat = threading.Thread(target=operator, daemon=True)
        beat.start()
        try:
            deadline = time.monotonic() + 30
            while loop.frame_size() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            truth = fake.truth()
            loop.select_target("bench", Box(*truth["box"]))
            deadline = time.monotonic() + 15
            while True:
                try:
                    loop.arm("bench")
                    break
                except SupervisorError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.2)
            time.sleep(a.duration_s)
            log = fake.log()
            figures: dict[str, Any] = dict(
                follow_figures(log, standoff_m=settings.pipeline.guidance.standoff_m))
            figures.update(loss=a.loss, latency_ms=a.latency_ms, scenario=a.scenario, sea=a.sea,
                           tracker=a.tracker, controller=a.controller, losses=loop.supervisor.losses,
                           holds=loop.supervisor.holds, link=fake.truth()["link"],
                           events=loop.supervisor.events[-20:])
            if a.series:
                step = 10
                figures["series"] = [(log["t_s"][i], round(log["range_m"][i], 2), log["mode"][i],
                                      log["visibility"][i]) for i in range(0, len(log["t_s"]), step)]
            print(json.dumps(finite(figures)))
        finally:
            stop.set()
            loop.stop()


if __name__ == "__main__":
    main()
