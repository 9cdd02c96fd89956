"""The live loop on its own (no server): a crashing tracker and a stalled perception stop the boat."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from usvdash.config import load_settings
from usvdash.pipeline.runner import LiveLoop
from usvdash.types import Box

CLIENT = "test-operator"


def _wait_for(predicate: Callable[[], object], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


@pytest.fixture()
def armed_loop() -> Iterator[LiveLoop]:
    overrides: dict[str, Any] = {"api.enable_viser": False, "sim.sea.state": "calm", "pipeline.tracker": "csrt"}
    settings = load_settings(**overrides)
    loop = LiveLoop(settings, sim_speed=2.0)
    loop.start()
    stop = threading.Event()

    def heartbeat() -> None:  # the operator's link, bounded in time
        deadline = time.monotonic() + 60
        while not stop.wait(0.05) and time.monotonic() < deadline:
            loop.safety.heartbeat(CLIENT)

    beat = threading.Thread(target=heartbeat, daemon=True)
    try:
        loop.safety.acquire_lease(CLIENT)
        loop.control_socket_opened(CLIENT)
        beat.start()
        assert _wait_for(lambda: loop.truth()["box"] is not None, 10)
        x, y, w, h = loop.truth()["box"]
        loop.select_target(Box(x - 3, y - 3, w + 6, h + 6))
        assert _wait_for(lambda: loop.tracker_healthy, 10), loop.status()
        loop.arm(CLIENT)
        assert _wait_for(lambda: loop.status()["thrust"]["left_n"] != 0.0, 5), loop.status()
        yield loop
    finally:
        stop.set()
        loop.stop()


def test_a_crashing_tracker_disarms_and_zeroes_thrust(armed_loop: LiveLoop, monkeypatch: pytest.MonkeyPatch) -> None:
    loop = armed_loop

    def crash(frame: object) -> None:
        raise RuntimeError("simulated tracker crash")

    monkeypatch.setattr(loop.tracker, "update", crash)  # the fault is injected at the tracker edge only
    assert _wait_for(lambda: not loop.safety.armed, 2)
    assert _wait_for(lambda: loop.status()["thrust"] == {"left_n": 0.0, "right_n": 0.0}, 1)
    status = loop.status()
    assert "simulated tracker crash" in status["fault"] and status["mode"] == "idle"
    t0 = status["t_s"]  # and the loop keeps running
    assert _wait_for(lambda: loop.status()["t_s"] > t0 + 0.2, 2)


def test_a_stalled_perception_thread_stops_autonomous_thrust(
        armed_loop: LiveLoop, monkeypatch: pytest.MonkeyPatch) -> None:
    loop = armed_loop
    gate = threading.Event()

    def hang(frame: object) -> None:  # the tracker never returns (until the test ends)
        gate.wait(5)
        raise RuntimeError("released")

    monkeypatch.setattr(loop.tracker, "update", hang)
    start = time.monotonic()
    assert _wait_for(lambda: loop.status()["thrust"] == {"left_n": 0.0, "right_n": 0.0}, 3)
    # setpoints expire after 1 s of wall time (0.5 s here: sim runs 2x), never later
    assert time.monotonic() - start < 1.5
    gate.set()
