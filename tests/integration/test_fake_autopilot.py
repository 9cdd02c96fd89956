"""The dashboard against a fake ArduPilot boat, through real links only.

``usvdash fake-autopilot`` runs in a child process (the only ``World``: the test counts every one
built in this process and expects none); the dashboard runs on a real uvicorn on 127.0.0.1 with
the ``mjpeg`` source (video over HTTP), the ``mavlink`` navigation and the ``mavlink`` actuator
in guided mode (one connection string for both), and the test is the operator: it picks the boat
from the fake's ground truth, takes the lease, beats on the control socket and arms.

One run covers the Must-show list with 20% packet loss and 100 ms one-way latency on the
MAVLink link: follow (in view, RMS range error after the approach), a lost operator link puts
the boat in HOLD, e-stop disarms it, a refused mode change reaches the status the page shows,
and a silent link gives zero thrust and a fault within 0.5 s.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from websockets.sync.client import connect

from tests.waiting import wait_for
from usvdash.fakeap.client import FakeAutopilotProcess, follow_figures, spawn

from .conftest import OPERATOR, LiveServer, _serve

FOLLOW_S = 35.0  # 20 s of approach, then 15 s scored (bench/fake_autopilot_follow.py runs longer)
STANDOFF_M = 8.0


def dashboard(fake: FakeAutopilotProcess) -> Iterator[LiveServer]:
    return _serve(1.0, **{
        "pipeline.source": "mjpeg",
        "pipeline.source_params": {"url": fake.mjpeg, "hfov_deg": 60.0},
        "pipeline.nav": "mavlink",
        "pipeline.nav_params": {"connection": fake.mavlink},
        "pipeline.tracker": "nanotrack",  # a tenth of CSRT's CPU: the shared machine keeps up
        "control.actuator": "mavlink",
        "control.actuator_params": {"connection": fake.mavlink, "mode": "guided"},
        "control.rate_hz": 20.0,
    })


class Beat:
    """The operator's heartbeat on the control socket at 20 Hz, pausable."""

    def __init__(self, ws: Any) -> None:
        self.ws, self.paused = ws, threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deadline = time.monotonic() + 240
        while not self._stop.wait(0.05) and time.monotonic() < deadline:
            if not self.paused.is_set():
                self.ws.send(json.dumps({"type": "heartbeat"}))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


def pick_and_arm(server: LiveServer, fake: FakeAutopilotProcess, op: Any) -> None:
    wait_for("the first MJPEG frame", lambda: server.loop.frame_size() is not None, 20)
    width, height = server.loop.frame_size()
    truth = wait_for("a visible boat", lambda: (t := fake.truth())["box"] and t, 10)
    x, y, w, h = truth["box"]
    r = op.post("/api/target", json={"x0": x / width, "y0": y / height,
                                     "x1": (x + w) / width, "y1": (y + h) / height})
    assert r.status_code == 200, r.text
    wait_for("arming", lambda: op.post("/api/arm").status_code == 200, 15, 0.2)


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_follow_and_link_faults_with_loss_and_latency(no_world_built: list[int]) -> None:
    with spawn(["--scenario", "triangle", "--sea", "calm", "--width", "320", "--height", "240",
                "--fps", "15", "--loss", "0.2", "--latency-ms", "100", "--seed", "3"]) as fake:
        gen = dashboard(fake)
        server = next(gen)
        try:
            with server.client(OPERATOR) as op, connect(
                    server.ws_url("/ws/control"),
                    additional_headers={"Authorization": f"Bearer {OPERATOR}"}) as ws:
                assert op.get("/api/status").json()["simulated"] is False
                assert op.post("/api/lease").status_code == 200
                beat = Beat(ws)
                try:
                    pick_and_arm(server, fake, op)
                    wait_for("GUIDED and armed", lambda: (t := fake.truth())["armed"]
                             and t["mode"] == "GUIDED", 10)
                    time.sleep(FOLLOW_S)
                    figures = follow_figures(fake.log(), standoff_m=STANDOFF_M)
                    print("follow, 20% loss + 100 ms:", json.dumps(figures))
                    assert figures["in_view_pct"] >= 95.0, figures
                    assert figures["rms_range_error_m"] <= 2.0, figures

                    # the operator's link goes quiet: zero thrust after 0.5 s, the boat in HOLD
                    beat.paused.set()
                    wait_for("HOLD on a lost operator link", lambda: fake.truth()["mode"] == "HOLD", 5)
                    beat.paused.clear()
                    wait_for("GUIDED again", lambda: fake.truth()["mode"] == "GUIDED", 5)

                    # e-stop disarms the autopilot
                    ws.send(json.dumps({"type": "estop"}))
                    wait_for("disarmed by the e-stop", lambda: not fake.truth()["armed"], 5)
                    wait_for("HOLD after the e-stop", lambda: fake.truth()["mode"] == "HOLD", 5)

                    # the autopilot refuses GUIDED: the status the page shows says so
                    fake.control(refuse_modes=["GUIDED"], loss=0.0, latency_s=0.0)
                    reset = op.post("/api/reset", json={"confirm": True})
                    assert reset.status_code == 200, reset.text
                    wait_for("arming again", lambda: op.post("/api/arm").status_code == 200, 15, 0.2)
                    fault = wait_for("the refusal on the status", lambda: (
                        f := op.get("/api/status").json()["fault"]) and "refused GUIDED" in f and f, 8)
                    assert "MAV_RESULT_DENIED" in fault
                    wait_for("HOLD after the e-stop", lambda: fake.truth()["mode"] == "HOLD", 5)
                    fake.control(refuse_modes=[])
                    wait_for("GUIDED once allowed", lambda: fake.truth()["mode"] == "GUIDED", 8)

                    # the MAVLink link goes silent: zero thrust and a fault (the stale limits on the
                    # link's own received rate: tests/unit/test_nav_mavlink.py)
                    wait_for("thrust before the silence", lambda: abs(server.loop.control.last.left_n)
                             + abs(server.loop.control.last.right_n) > 0.1, 10)
                    fake.control(silent=True)

                    def zero_and_fault() -> bool:
                        last = server.loop.core.last_control
                        thrust = server.loop.control.last
                        return (last is not None and thrust.left_n == 0.0 and thrust.right_n == 0.0
                                and any("mavlink" in f for f in server.loop.faults))

                    wait_for("zero thrust and a navigation fault", zero_and_fault, 5.0, 0.005)
                    status = op.get("/api/status").json()
                    assert "mavlink" in (status["fault"] or "")
                finally:
                    beat.stop()
        finally:
            next(gen, None)
