"""``usvdash serve`` runs the loop in its own process: what happens when either process dies.

Real processes only: ``usvdash serve`` in a subprocess (its loop process a child of it), the
operator on HTTP and ``/ws/control`` on 127.0.0.1, and as the actuator either the simulator (the
thrust read back from the loop's own recording) or the fake ArduPilot boat over MAVLink on
loopback (``usvdash fake-autopilot``: its ``thrust`` and ``mode`` are what a real Rover would do
with the commands it got, GUIDED timeout and GCS failsafe included).

- kill -9 of the API process while armed: the loop process sees its pipe close, zeroes the
  thrust at once (long before the supervisor's heartbeat timeout would) and exits, the recording
  finished;
- kill -9 of the loop process while armed: the API says so (status fault, arm refused with 503),
  and the autopilot, no longer hearing the ground station, goes to HOLD on its own failsafe.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import psutil
import pytest
from websockets.sync.client import connect

from tests.browser.server import OPERATOR_TOKEN, Server, start_server, stop_server
from tests.waiting import wait_for
from usvdash.fakeap.client import FakeAutopilotProcess, spawn
from usvdash.recording import records as R
from usvdash.recording.reader import open_recording

STILL_N = 0.05
"""The thrusters' lag (the simulated boat's) takes the applied thrust to zero smoothly."""
HEARTBEAT_TIMEOUT_S = 0.5
"""``safety.heartbeat_timeout_s``'s default: the bound on zero thrust after the operator is gone."""


def loop_process(srv: Server) -> psutil.Process:
    """The serve process's loop child (multiprocessing's spawn), not its resource tracker."""
    def find() -> psutil.Process | None:
        for child in psutil.Process(srv.proc.pid).children():
            if "spawn_main" in " ".join(child.cmdline()):
                return child
        return None
    found: psutil.Process = wait_for("the loop process", find, 30)
    return found

def end_run(srv: Server, beat: Beat | None) -> None:
    """The ground station's heartbeat stopped, and the server, unless a test killed it already."""
    if beat is not None:
        beat.close()
    if srv.proc.poll() is None:
        stop_server(srv)
    else:
        srv.log_file.close()



class Beat:
    """The operator's control socket, beating at 20 Hz until stopped (or the server goes)."""

    def __init__(self, srv: Server) -> None:
        self.ws = connect(srv.base_url.replace("http", "ws") + "/ws/control",
                          additional_headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"})
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deadline = time.monotonic() + 120
        while not self._stop.wait(0.05) and time.monotonic() < deadline:
            try:
                self.ws.send(json.dumps({"type": "heartbeat"}))
            except Exception:  # the server went away: the test checks what followed
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.ws.close()


def pick_and_arm(srv: Server, width: int, height: int, box: Any) -> None:
    x, y, w, h = box
    wait_for("the first frame", lambda: srv.status()["camera_hz"] > 0, 20)
    r = srv.operator.post("/api/target", json={"x0": x / width, "y0": y / height,
                                               "x1": (x + w) / width, "y1": (y + h) / height})
    assert r.status_code == 200, r.text
    answers: list[str] = []

    def arm() -> bool:
        r = srv.operator.post("/api/arm")
        answers.append(r.text)
        return r.status_code == 200

    try:
        wait_for("arming", arm, 20, 0.2)
    except AssertionError:
        raise AssertionError(f"arming refused: {answers[-1]}") from None


@pytest.fixture
def recording_on(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")  # tests/conftest.py switches it off


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_kill_9_of_the_api_while_armed_zeroes_thrust_and_ends_the_loop(tmp_path: Path, recording_on: None) -> None:
    srv = start_server(tmp_path, 1.0, ["--tracker", "csrt", "--record-dir", str(tmp_path / "rec")])
    beat = None
    try:
        loop = loop_process(srv)
        assert srv.operator.post("/api/lease").status_code == 200
        beat = Beat(srv)
        truth = wait_for("the boat in view", lambda: (t := srv.truth())["box"] and t, 20)
        pick_and_arm(srv, 640, 480, truth["box"])
        wait_for("thrust", lambda: abs((s := srv.status()["thrust"])["left_n"]) + abs(s["right_n"]) > 0.1, 20)
        killed_at = time.monotonic()
        os.kill(srv.proc.pid, signal.SIGKILL)
        srv.proc.wait(10)
        loop.wait(timeout=10)  # the loop process ends by itself
        took_s = time.monotonic() - killed_at
    finally:
        end_run(srv, beat)
    print(f"API killed -> loop process gone after {took_s:.2f} s")
    log = srv.log_tail(20000)
    assert "the API process is gone: stopping the loop" in log, log
    files = sorted((tmp_path / "rec").glob("*.mcap"))
    assert len(files) == 1
    recording = open_recording(files[0])
    assert recording.complete, "the loop's stop finished the recording"
    thrust = [(t, r["left_n"], r["right_n"]) for t, r in recording.series[R.THRUST.name]]
    assert any(abs(left) + abs(right) > 0.1 for _, left, right in thrust), "it was driving"
    last_t, left, right = thrust[-1]
    assert (left, right) == (0.0, 0.0), f"the last thrust the loop recorded: {thrust[-5:]}"
    # zero within the heartbeat timeout of the kill (the recording's clock is the simulator's, at 1x)
    driving = [t for t, left_n, right_n in thrust if abs(left_n) + abs(right_n) > 0.0]
    assert last_t - driving[-1] <= HEARTBEAT_TIMEOUT_S + 0.5, thrust[-30:]


@pytest.fixture
def fake_boat() -> Iterator[FakeAutopilotProcess]:
    with spawn(["--scenario", "triangle", "--sea", "calm", "--width", "320", "--height", "240",
                "--fps", "15", "--seed", "3", "--gcs-failsafe-s", "1.0"]) as fake:
        yield fake


def serve_on(fake: FakeAutopilotProcess, tmp_path: Path) -> Server:
    env = {"USVDASH_PIPELINE__SOURCE": "mjpeg",
           "USVDASH_PIPELINE__SOURCE_PARAMS": json.dumps({"url": fake.mjpeg, "hfov_deg": 60.0}),
           "USVDASH_PIPELINE__NAV": "mavlink",
           "USVDASH_PIPELINE__NAV_PARAMS": json.dumps({"connection": fake.mavlink}),
           "USVDASH_CONTROL__ACTUATOR": "mavlink",
           "USVDASH_CONTROL__ACTUATOR_PARAMS": json.dumps({"connection": fake.mavlink, "mode": "guided"}),
           "USVDASH_CONTROL__RATE_HZ": "20"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        return start_server(tmp_path, 1.0, ["--tracker", "nanotrack"])
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def armed_guided(srv: Server, fake: FakeAutopilotProcess) -> Beat:
    assert srv.operator.post("/api/lease").status_code == 200
    beat = Beat(srv)
    truth = wait_for("a visible boat", lambda: (t := fake.truth())["box"] and t, 20)
    width, height = truth["frame_size"]
    pick_and_arm(srv, width, height, truth["box"])
    wait_for("GUIDED and armed", lambda: (t := fake.truth())["armed"] and t["mode"] == "GUIDED", 15)
    return beat


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_kill_9_of_the_loop_process_is_reported_and_the_autopilot_holds(
        fake_boat: FakeAutopilotProcess, tmp_path: Path) -> None:
    srv = serve_on(fake_boat, tmp_path)
    beat = None
    try:
        loop = loop_process(srv)
        beat = armed_guided(srv, fake_boat)
        loop.send_signal(signal.SIGKILL)
        loop.wait(10)
        status = wait_for("the API to notice", lambda: "killed by signal 9" in (
            (s := srv.status())["fault"] or "") and s, 5)
        assert status["armed"] is False and status["loop_hz"] == 0.0
        refused = srv.operator.post("/api/arm")
        assert refused.status_code == 503, refused.text
        assert "loop process was killed" in refused.json()["detail"]
        health = srv.viewer.get("/api/health")  # the web side keeps answering, and says the loop is gone
        assert health.status_code == 200 and health.json()["ok"] is False
        # the autopilot's own failsafe: no ground-station heartbeat for gcs_failsafe_s -> HOLD
        wait_for("HOLD from the autopilot's failsafe", lambda: fake_boat.truth()["mode"] == "HOLD", 10)
        wait_for("zero thrust on the boat", lambda: max(map(abs, fake_boat.truth()["thrust"])) < 0.05, 5)
        events = " ".join(text for _, text in fake_boat.truth()["events"])
        assert "GCS failsafe" in events
        srv.proc.send_signal(signal.SIGTERM)
        assert srv.proc.wait(10) == 0
    finally:
        end_run(srv, beat)


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_kill_9_of_the_api_over_mavlink_zeroes_the_boat_at_once(
        fake_boat: FakeAutopilotProcess, tmp_path: Path) -> None:
    srv = serve_on(fake_boat, tmp_path)
    beat = None
    try:
        loop = loop_process(srv)
        beat = armed_guided(srv, fake_boat)
        wait_for("the boat under way", lambda: abs(sum(fake_boat.truth()["thrust"])) > 0.1, 20)
        os.kill(srv.proc.pid, signal.SIGKILL)
        t0 = time.monotonic()
        # zero thrust in GUIDED is a zero speed and turn-rate target (the autopilot brakes), or HOLD
        wait_for("a zero target or HOLD", lambda: (t := fake_boat.truth())["guided"] == [0.0, 0.0]
                 or t["mode"] == "HOLD", HEARTBEAT_TIMEOUT_S + 1.0, 0.02)
        took_s = time.monotonic() - t0
        loop.wait(10)
        wait_for("HOLD once the loop is gone", lambda: fake_boat.truth()["mode"] == "HOLD", 10)
        wait_for("zero thrust on the boat", lambda: max(map(abs, fake_boat.truth()["thrust"])) < 0.05, 5)
    finally:
        end_run(srv, beat)
    print(f"API killed -> zero target or HOLD on the boat after {took_s:.2f} s")
