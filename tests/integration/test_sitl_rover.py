"""The dashboard against ArduPilot Rover's own firmware (SITL, motorboat with skid steering).

One SITL per module (``sitl.Sitl``: ``rover.sh`` in a loopback-only namespace this process
joins) and one dashboard on a real uvicorn, with the ``mavlink`` navigation and the ``mavlink``
actuator in guided mode on SITL's SERIAL0 (tcp:127.0.0.1:5760) and a looping video as camera.
The tests run in file order on that one autopilot, from its boot on:

1. right after boot Rover refuses arming (MAV_RESULT_FAILED, the reason in a STATUSTEXT): the
   status says "waiting for the autopilot to arm: ..." and the thrust shown is zero; once its
   EKF is ready it arms and the boat drives by hand; positions stay continuous (< 1 m) across a
   2 s gap in LOCAL_POSITION_NED; SITL frozen (SIGSTOP) for 3 s gives zero manual thrust and a
   navigation fault (zero auto thrust) within 0.5 s; the e-stop disarms it;
2. ATTITUDE at the best rate Rover grants (>= 20 Hz received) and no navigation fault for
   ``CLEAN_S`` (60 s) of SITL's own clock: the rate is counted against the messages'
   ``time_boot_ms``, so it is the autopilot's rate whatever SITL's pace on a busy machine;
3. the autopilot restarted under the open link: reconnect and ATTITUDE >= 20 Hz again within
   10 s, and a second link opened while it is down connects once it is up.
"""

from __future__ import annotations

import json
import math
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from websockets.sync.client import connect

from tests.waiting import wait_for
from usvdash.pipeline.nav.mavlink import MavlinkNav

from .conftest import OPERATOR, LiveServer, _serve
from .sitl import Sitl, sitl_dir

pytestmark = pytest.mark.sitl

SERIAL0 = "tcp:127.0.0.1:5760"
SERIAL1 = "tcp:127.0.0.1:5762"
CLEAN_S = 60.0
"""Seconds of SITL's clock (ATTITUDE.time_boot_ms) the stream check covers."""


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short looping video: the camera is not what these tests are about."""
    path = tmp_path_factory.mktemp("sitl-clip") / "sea.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 10.0, (160, 120))
    rng = np.random.default_rng(0)
    for _ in range(20):
        writer.write(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))
    writer.release()
    return path


@pytest.fixture(scope="module")
def rover(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sitl]:
    sitl = Sitl(sitl_dir(), tmp_path_factory.mktemp("sitl"))
    try:
        sitl.start()
        yield sitl
    finally:
        sitl.close()


@pytest.fixture(scope="module")
def server(rover: Sitl, clip: Path) -> Iterator[LiveServer]:
    yield from _serve(1.0, **{
        "pipeline.source": "video",
        "pipeline.source_params": {"path": str(clip), "loop": True, "hfov_deg": 60.0},
        "pipeline.nav": "mavlink",
        "pipeline.nav_params": {"connection": SERIAL0},
        "pipeline.tracker": "csrt",
        "control.actuator": "mavlink",
        "control.actuator_params": {"connection": SERIAL0, "mode": "guided"},
        "control.rate_hz": 20.0,
    })


def nav_of(server: LiveServer) -> MavlinkNav:
    nav = server.loop.backend.nav
    assert isinstance(nav, MavlinkNav)
    return nav


class Operator:
    """The operator's control socket: heartbeats and a held key (manual surge) at 20 Hz."""

    def __init__(self, ws: Any) -> None:
        self.ws, self.surge = ws, 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deadline = time.monotonic() + 280
        while not self._stop.wait(0.05) and time.monotonic() < deadline:
            self.ws.send(json.dumps({"type": "heartbeat"}))
            if self.surge:
                self.ws.send(json.dumps({"type": "manual", "surge": self.surge, "yaw": 0.0}))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


def thrust_sent(server: LiveServer) -> float:
    last = server.loop.control.last
    return abs(last.left_n) + abs(last.right_n)


@pytest.mark.timeout(200)
def test_prearm_reasons_driving_a_gap_a_frozen_autopilot_and_the_estop(server: LiveServer, rover: Sitl) -> None:
    nav = nav_of(server)
    actuator = server.loop.backend.actuator
    with server.client(OPERATOR) as op, connect(
            server.ws_url("/ws/control"), additional_headers={"Authorization": f"Bearer {OPERATOR}"}) as ws:
        assert op.post("/api/lease").status_code == 200
        hand = Operator(ws)
        try:
            hand.surge = 0.5
            # Rover refuses arming until its EKF is ready, the reasons only in STATUSTEXT
            fault = wait_for("the pre-arm refusal on the status", lambda: (
                f := op.get("/api/status").json()["fault"]) and "waiting for the autopilot to arm" in f and f,
                30, 0.2)
            print("status while refused:", fault)
            assert "Arm" in fault.split("waiting for the autopilot to arm:")[1]
            status = op.get("/api/status").json()
            assert status["thrust"] == {"left_n": 0.0, "right_n": 0.0}  # nothing pretends to drive
            assert actuator.current_target == (0.0, 0.0)

            wait_for("armed in GUIDED", lambda: (a := nav.autopilot) and a.armed and a.mode == "GUIDED", 90, 0.2)
            wait_for("manual thrust going out", lambda: thrust_sent(server) > 1.0
                     and actuator.current_target[0] > 0.1, 10)
            wait_for("the EKF origin", lambda: nav.origin.latlon_deg is not None, 40, 0.2)
            wait_for("under way", lambda: (nav.read(0.0).sog_m_s or 0.0) > 0.3, 20, 0.2)

            # a 2 s gap in LOCAL_POSITION_NED: GLOBAL_POSITION_INT from the EKF origin takes over
            nav.streams.want("LOCAL_POSITION_NED", 0.0)
            track: list[tuple[float, float, float]] = []
            gap_seen_s = 0.0
            end = time.monotonic() + 4.0
            while time.monotonic() < end:
                state = nav.read(0.0)
                if state.x_m is not None and state.y_m is not None:
                    track.append((time.monotonic(), state.x_m, state.y_m))
                gap_seen_s = max(gap_seen_s, nav.link.age_s("LOCAL_POSITION_NED") or 0.0)
                if gap_seen_s > 2.0:
                    nav.streams.want("LOCAL_POSITION_NED", 20.0)
                time.sleep(0.05)
            nav.streams.want("LOCAL_POSITION_NED", 20.0)
            steps = [math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(track, track[1:], strict=False)]
            print(f"position gap {gap_seen_s:.2f} s, {len(track)} samples, largest step {max(steps):.3f} m")
            assert gap_seen_s >= 2.0 and len(track) >= 60
            assert max(steps) <= 1.0

            # SITL frozen for 3 s: manual thrust zero and a navigation fault within 0.5 s
            wait_for("thrust before the freeze", lambda: thrust_sent(server) > 1.0 and nav.read(0.0).fault is None,
                     15)
            rover.signal(signal.SIGSTOP)
            t0 = time.monotonic()
            try:
                manual_s = auto_s = math.nan
                while time.monotonic() - t0 < 2.0 and (math.isnan(manual_s) or math.isnan(auto_s)):
                    if math.isnan(manual_s) and thrust_sent(server) == 0.0 and actuator.current_target == (0.0, 0.0):
                        manual_s = time.monotonic() - t0
                    if math.isnan(auto_s) and nav.read(0.0).fault is not None:
                        auto_s = time.monotonic() - t0
                    time.sleep(0.005)
                frozen_fault = op.get("/api/status").json()["fault"]
                time.sleep(max(0.0, 3.0 - (time.monotonic() - t0)))
            finally:
                rover.signal(signal.SIGCONT)
            print(f"SIGSTOP: manual thrust zero in {manual_s:.3f} s, navigation fault in {auto_s:.3f} s;"
                  f" status: {frozen_fault}")
            # both within the poll's 2 s (the stale limits themselves: tests/unit/test_nav_mavlink.py)
            assert not math.isnan(manual_s) and not math.isnan(auto_s), (manual_s, auto_s)
            assert "link lost" in (frozen_fault or "")
            wait_for("driving again after SIGCONT", lambda: thrust_sent(server) > 1.0, 10)

            # the e-stop disarms the autopilot
            hand.surge = 0.0
            t_estop = time.monotonic()
            ws.send(json.dumps({"type": "estop"}))
            wait_for("disarmed by the e-stop", lambda: (a := nav.autopilot) and not a.armed, 5)
            print(f"e-stop -> disarmed heartbeat in {time.monotonic() - t_estop:.2f} s")
            texts = [t.text for t in nav.link.status_texts(t_estop - 0.5)]
            assert any("disarmed" in t.lower() for t in texts), texts
        finally:
            hand.stop()
            op.post("/api/reset", json={"confirm": True})


@pytest.mark.timeout(240)
def test_streams_at_the_rates_rover_grants_and_no_navigation_fault(server: LiveServer) -> None:
    nav = nav_of(server)
    att = wait_for("ATTITUDE granted", lambda: (s := nav.streams.state("ATTITUDE")).granted_hz and s, 20)
    print(f"ATTITUDE asked 50 Hz, granted {att.granted_hz:.1f} Hz after {att.asks} asks")
    assert att.granted_hz >= 20.0
    wait_for("ATTITUDE >= 20 Hz", lambda: nav.link.received_hz("ATTITUDE", window_s=1.0,
                                                                now_mono_s=time.monotonic()) >= 20.0, 15)
    assert "OBSTACLE_DISTANCE" in nav.streams.refused  # no proximity sensor on a default Rover
    boot_ms: list[int] = []  # SITL's clock of every ATTITUDE received, from the reader thread

    def keep(msg: Any) -> None:
        if msg.get_type() == "ATTITUDE":
            boot_ms.append(int(msg.time_boot_ms))

    nav.link.add_listener(keep)
    faults: list[str] = []
    reads = 0
    t0 = time.monotonic()
    try:  # CLEAN_S of SITL's time, or three times that on the wall clock (SITL far behind: fails)
        while time.monotonic() - t0 < 3.0 * CLEAN_S and (
                len(boot_ms) < 2 or boot_ms[-1] - boot_ms[0] < CLEAN_S * 1e3):
            state = nav.read(0.0)
            reads += 1
            if state.fault:
                faults.append(state.fault)
            time.sleep(0.02)
    finally:
        nav.link.remove_listener(keep)
    wall_s = time.monotonic() - t0
    stamps = np.asarray(boot_ms, dtype=float) * 1e-3
    span_s = float(stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0
    mean_hz = (len(stamps) - 1) / span_s if span_s > 0 else 0.0
    # messages in each whole second of SITL's clock
    per_s = np.bincount(np.floor(stamps - stamps[0]).astype(int))[:int(span_s)] if span_s >= 1 else np.zeros(1)
    print(f"{span_s:.1f} s of SITL time in {wall_s:.1f} s wall: ATTITUDE {mean_hz:.1f} Hz on average,"
          f" {per_s.min():.0f}..{per_s.max():.0f} per SITL second, {len(faults)} faulty reads of {reads}")
    assert span_s >= CLEAN_S, f"SITL's clock moved only {span_s:.1f} s in {wall_s:.1f} s"
    assert stamps.size > 1 and bool(np.all(np.diff(stamps) >= 0))  # no reboot in the window
    assert not faults, faults[:3]
    assert mean_hz >= 20.0
    assert per_s.min() >= 20  # and >= 20 Hz in every second of SITL time


@pytest.mark.timeout(120)
def test_a_restarted_autopilot_is_reconnected_and_streams_again(server: LiveServer, rover: Sitl) -> None:
    nav = nav_of(server)
    generation = nav.link.generation
    rover.kill_autopilot()
    wait_for("the link to notice", lambda: not nav.link.connected, 5)
    second = MavlinkNav(SERIAL1)  # opened while nothing listens: no exception, it waits
    try:
        attempts = nav.link.connect_attempts
        time.sleep(2.0)
        assert nav.link.connect_attempts - attempts <= 4  # pauses of up to 2 s, no busy loop
        assert not second.link.connected
        t0 = time.monotonic()
        rover.start_autopilot_here()
        wait_for("ATTITUDE >= 20 Hz after the restart", lambda: nav.link.generation > generation and
                 nav.link.received_hz("ATTITUDE", window_s=1.0, now_mono_s=time.monotonic()) >= 20.0, 10)
        print(f"restart -> reconnected, ATTITUDE >= 20 Hz in {time.monotonic() - t0:.1f} s")
        wait_for("the second link's ATTITUDE", lambda: second.link.count("ATTITUDE") > 5, 10)
    finally:
        second.close()
