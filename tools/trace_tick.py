"""Trace one tick of the live loop: which of the package's files run, and how many calls cross files.

One tick is one camera frame (``perceive_once``: tracker, verdict, guidance, publishing) and one
control period (``control_once``: navigation, avoidance, controller, mixer, gate, actuator), each
traced with ``sys.setprofile`` on the thread that runs it, after warm-up, with a target locked and
autonomy armed. A hop is a call from code in one file of the package to code in another. The
links' own I/O threads (MAVLink readers, the camera's reader) are not traced. docs/architecture.md
is checked against this output.

Usage:
    python tools/trace_tick.py                  # the simulator
    python tools/trace_tick.py --world mavlink  # the fake autopilot (MAVLink + MJPEG) on loopback
    python tools/trace_tick.py --files          # also list the files and the hops between them
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import usvdash
from usvdash.config import load_settings
from usvdash.live import LiveLoop, build_backend
from usvdash.types import Box

PACKAGE = Path(usvdash.__file__).resolve().parent
WORLD = "usvdash/sim/"
"""The simulated world's files: they run in a tick on the simulator, not on a boat."""
CLIENT = "trace"
PERIOD_S = 0.02


class CallTrace:
    """Files of the package that ran, and calls between two of its files (caller -> callee)."""

    def __init__(self) -> None:
        self.files: set[str] = set()
        self.hops: collections.Counter[tuple[str, str]] = collections.Counter()
        self._names: dict[str, str | None] = {}

    def _name(self, filename: str) -> str | None:
        if filename not in self._names:
            path = Path(filename).resolve()
            self._names[filename] = (str(path.relative_to(PACKAGE.parent))
                                     if path.is_relative_to(PACKAGE) else None)
        return self._names[filename]

    def profile(self, frame: FrameType, event: str, arg: Any) -> None:
        if event != "call":
            return
        callee = self._name(frame.f_code.co_filename)
        if callee is None:
            return
        self.files.add(callee)
        caller = self._name(frame.f_back.f_code.co_filename) if frame.f_back is not None else None
        if caller is not None and caller != callee:
            self.hops[(caller, callee)] += 1

    def summary(self, *, with_files: bool) -> dict[str, Any]:
        loop_files = {f for f in self.files if not f.startswith(WORLD)}
        out: dict[str, Any] = {
            "files": len(self.files), "cross_file_hops": sum(self.hops.values()),
            # the same without the simulated world's own files (what a real boat runs instead)
            "loop_files": len(loop_files),
            "loop_cross_file_hops": sum(n for (a, b), n in self.hops.items() if a in loop_files and b in loop_files),
        }
        if with_files:
            out["file_list"] = sorted(self.files)
            out["hop_list"] = [f"{a} -> {b}: {n}" for (a, b), n in self.hops.most_common()]
        return out


@contextmanager
def traced(trace: CallTrace) -> Iterator[None]:
    sys.setprofile(trace.profile)
    try:
        yield
    finally:
        sys.setprofile(None)


@dataclass
class World:
    loop: LiveLoop
    truth_box: Callable[[], Box | None]
    pace: Callable[[], None]  # between periods: nothing for the simulator, real time for real links
    close: Callable[[], None]


def warm_up(world: World, *, periods: int) -> None:
    """Lock the target, take the lease and arm; then ``periods`` periods with frames and heartbeats."""
    loop = world.loop
    deadline = time.monotonic() + 60.0
    while (target := world.truth_box()) is None:
        loop.control_once(PERIOD_S)
        loop.perceive_once()
        world.pace()
        if time.monotonic() > deadline:
            raise TimeoutError("the target never came into view")
    loop.acquire_lease(CLIENT)
    loop.control_link_opened(CLIENT)
    loop.heartbeat(CLIENT)
    loop.select_target(CLIENT, target)
    for i in range(periods):
        loop.heartbeat(CLIENT)
        loop.control_once(PERIOD_S)
        loop.perceive_once()
        world.pace()
        if i == periods // 4:
            loop.arm(CLIENT)
        if time.monotonic() > deadline:
            raise TimeoutError("warm-up took over 60 s")
    if not loop.status().get("armed"):
        raise RuntimeError(f"not armed after warm-up: {loop.status().get('reason')}")


def trace_tick(world: World, *, with_files: bool) -> dict[str, Any]:
    loop = world.loop
    frame_trace, period_trace = CallTrace(), CallTrace()
    deadline = time.monotonic() + 10.0
    while True:
        loop.heartbeat(CLIENT)
        with traced(frame_trace):
            if loop.perceive_once() is not None:
                break
        frame_trace = CallTrace()  # no new frame: that call was not a frame's work
        loop.control_once(PERIOD_S)
        world.pace()
        if time.monotonic() > deadline:
            raise TimeoutError("no frame within 10 s")
    with traced(period_trace):
        loop.control_once(PERIOD_S)
    both = CallTrace()
    both.files = frame_trace.files | period_trace.files
    both.hops = frame_trace.hops + period_trace.hops
    return {"tick": both.summary(with_files=with_files),
            "frame": frame_trace.summary(with_files=with_files),
            "period": period_trace.summary(with_files=with_files)}


def sim_world() -> World:
    settings = load_settings(**{"pipeline.tracker": "nanotrack"})
    backend = build_backend(settings)
    loop = LiveLoop(settings, backend=backend, clock=backend.now_s)  # heartbeats on the loop's clock

    def truth_box() -> Box | None:
        raw = loop.truth()["box"]
        return None if raw is None else Box(*raw)

    return World(loop, truth_box, lambda: None, loop.stop)


def mavlink_world() -> World:
    from usvdash.fakeap.client import spawn

    fake = spawn()
    overrides: dict[str, Any] = {
        "pipeline.source": "mjpeg", "pipeline.source_params": {"url": fake.mjpeg, "hfov_deg": 60.0},
        "pipeline.nav": "mavlink", "pipeline.nav_params": {"connection": fake.mavlink},
        "pipeline.tracker": "nanotrack",
        "control.actuator": "mavlink",
        "control.actuator_params": {"connection": fake.mavlink, "mode": "guided"},
    }
    loop = LiveLoop(load_settings(**overrides))

    def truth_box() -> Box | None:
        raw = fake.truth()["box"]
        return None if raw is None else Box(*raw)

    def close() -> None:
        loop.stop(timeout_s=2.0)
        fake.close()

    return World(loop, truth_box, lambda: time.sleep(PERIOD_S), close)


WORLDS = {"sim": sim_world, "mavlink": mavlink_world}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", choices=sorted(WORLDS), default="sim")
    parser.add_argument("--periods", type=int, default=100, help="warm-up periods after the pick")
    parser.add_argument("--files", action="store_true", help="list the files and hops")
    args = parser.parse_args(argv)
    world = WORLDS[args.world]()
    try:
        warm_up(world, periods=args.periods)
        result = {"world": args.world, **trace_tick(world, with_files=args.files)}
    finally:
        world.close()
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
