"""The live loop core on its own threads (no server): a crashing or hung tracker stops the boat.

Times are compared on the simulator's clock (telemetry ``t_s``), never against the wall clock, so a
busy machine changes how long a test takes, not whether it passes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from usvdash.config import load_settings
from usvdash.control.loop import ControlOutput
from usvdash.live import LiveLoop, build_backend
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.types import Box, TrackResult

CLIENT = "test-operator"


def _wait_for(predicate: Callable[[], object], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


class Recorder:
    """Every control period of the loop's own thread: sim time, thrust, the steering frame's stamp."""

    def __init__(self, loop: LiveLoop, limit: int = 20000) -> None:
        self.samples: list[dict[str, Any]] = []
        step = loop.core.control_once

        def recorded(dt_s: float) -> ControlOutput:  # wraps the real step; the thread calls it as before
            t_s = loop.backend.now_s()
            out = step(dt_s)
            latest = loop.core.latest
            if len(self.samples) < limit:
                self.samples.append({
                    "t_s": t_s, "thrust_left_n": out.thrust.left_n, "thrust_right_n": out.thrust.right_n,
                    "frame_t_s": latest.stamp_s if latest is not None else None,
                })
            return out

        loop.core.control_once = recorded  # type: ignore[method-assign]


@pytest.fixture()
def armed_loop() -> Iterator[LiveLoop]:
    """The oracle tracker behind the real perception, supervisor and control threads."""
    overrides: dict[str, Any] = {"api.enable_viser": False, "sim.sea.state": "calm"}
    settings = load_settings(**overrides)
    backend: Any = build_backend(settings)
    tracker = SwitchableTracker("oracle", ground_truth=backend.truth_box)
    loop = LiveLoop(settings, backend=backend, tracker=tracker)
    loop.start()
    stop = threading.Event()

    def heartbeat() -> None:  # the operator's link, bounded in time
        deadline = time.monotonic() + 60
        while not stop.wait(0.05) and time.monotonic() < deadline:
            loop.heartbeat(CLIENT)

    beat = threading.Thread(target=heartbeat, daemon=True)
    try:
        loop.acquire_lease(CLIENT)
        loop.control_link_opened(CLIENT)
        beat.start()
        assert _wait_for(lambda: loop.truth()["box"] is not None, 10)
        loop.select_target(CLIENT, Box(*loop.truth()["box"]))
        assert _wait_for(lambda: loop.status()["track_state"] == "tracking", 10), loop.status()
        loop.arm(CLIENT)
        assert _wait_for(lambda: loop.status()["thrust"]["left_n"] != 0.0, 5), loop.status()
        yield loop
    finally:
        stop.set()
        loop.stop()


def test_a_crashing_tracker_disarms_and_zeroes_thrust(armed_loop: LiveLoop) -> None:
    loop = armed_loop

    def crash(frame: np.ndarray) -> TrackResult:
        raise RuntimeError("simulated tracker crash")

    loop.tracker.update = crash  # type: ignore[method-assign]  # the fault enters at the tracker
    assert _wait_for(lambda: not loop.supervisor.armed, 5)
    assert _wait_for(lambda: loop.status()["thrust"] == {"left_n": 0.0, "right_n": 0.0}, 2)
    status = loop.status()
    assert "simulated tracker crash" in status["fault"] and status["mode"] == "idle"
    t0 = status["t_s"]  # and the loop keeps running
    assert _wait_for(lambda: loop.status()["t_s"] > t0 + 0.2, 5)


def test_a_hung_tracker_gives_zero_thrust_within_the_frame_age_limit_and_no_bursts(
    armed_loop: LiveLoop,
) -> None:
    loop = armed_loop
    safety = loop.settings.safety
    period_s = 1.0 / loop.settings.control.rate_hz
    release = threading.Event()

    def hang(frame: np.ndarray) -> TrackResult:  # 3 s (sim time at 1x) per frame, like a tracker stuck on a huge box
        release.wait(3.0)
        return loop.tracker._tracker.update(frame)  # then an answer, from a frame now stale

    recorder = Recorder(loop)
    loop.tracker.update = hang  # type: ignore[method-assign]
    # wait for the stall to be seen, then for one hung frame to finish (the burst chance)
    assert _wait_for(lambda: loop.status()["fault"] and "stale" in loop.status()["fault"], 10), \
        loop.status()
    last_stamp_s = loop.core.latest.stamp_s if loop.core.latest else 0.0
    assert _wait_for(lambda: loop.core.latest is not None and loop.core.latest.stamp_s > last_stamp_s, 10)
    assert _wait_for(lambda: not loop.supervisor.armed, 10), "stall_disarm_s must disarm"
    release.set()
    samples = list(recorder.samples)
    # the hung frame is the first one whose processing never ended before its age ran out
    hung_from = [s for s in samples if s["thrust_left_n"] == 0.0 and s["thrust_right_n"] == 0.0]
    assert hung_from, "thrust never reached zero"
    t_zero = hung_from[0]["t_s"]
    driving = [s for s in samples if s["t_s"] < t_zero]
    stamps_before = [s["t_s"] for s in driving]
    assert stamps_before, "no sample with thrust before the stall"
    # zero thrust came within max_frame_age_s + one control period of the last frame's capture
    assert t_zero - loop_capture_before(samples, t_zero) <= safety.max_frame_age_s + period_s + 0.05
    after = [s for s in samples if s["t_s"] >= t_zero]
    assert all(s["thrust_left_n"] == 0.0 and s["thrust_right_n"] == 0.0 for s in after), \
        "a stale frame produced a burst of thrust"


def loop_capture_before(samples: list[dict[str, Any]], t_zero: float) -> float:
    """The capture time of the last frame that steered before ``t_zero`` (from the samples)."""
    stamps = [s["frame_t_s"] for s in samples if s["t_s"] < t_zero and s.get("frame_t_s") is not None]
    assert stamps, "telemetry carries no frame capture time"
    return float(max(stamps))
