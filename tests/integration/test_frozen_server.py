"""Issue 27 item 6: a frozen operator link is a stale one (a real ``usvdash serve`` child, SIGSTOP 2 s).

An operator drives by hand at 20 Hz, each message stamped with its own clock (``t_ms``, as the
page does). The server is stopped for 2 s while the operator goes on sending (the messages wait
in the socket), then continued; the operator sends nothing for 0.5 s, then goes on. The thrust
the loop recorded (``/usvdash/thrust``, stamped on the wall clock) must be zero between the
server's return and the first fresh message, and non-zero again after it.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from usvdash.recording.reader import iter_messages

OPERATOR = "frozen-op-token"
HEARTBEAT_S = 0.05

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs POSIX SIGSTOP/SIGCONT")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(port: int, folder: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "USVDASH_API__OPERATOR_TOKENS": json.dumps([OPERATOR]),
           "USVDASH_API__VIEWER_TOKENS": json.dumps(["frozen-viewer-token"]), "USVDASH_SIM__SEA__STATE": "calm",
           "USVDASH_RECORDING__ENABLED": "true"}
    log = (folder / "serve.log").open("wb")
    proc = subprocess.Popen([sys.executable, "-m", "usvdash", "serve", "--host", "127.0.0.1", "--port", str(port),
                             "--no-viser", "--record-dir", str(folder / "rec")],
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        assert proc.poll() is None, (folder / "serve.log").read_text()[-3000:]
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200:
                return proc
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise AssertionError("usvdash serve did not answer within 90 s")


class Driver:
    """Manual commands at 20 Hz from a thread, stamped with ``t_ms``; ``hold`` pauses the sending."""

    def __init__(self, port: int, max_s: float = 60.0) -> None:
        self.ws = connect(f"ws://127.0.0.1:{port}/ws/control",
                          additional_headers={"Authorization": f"Bearer {OPERATOR}"})
        self.hold = threading.Event()
        self._stop = threading.Event()
        self._deadline = time.monotonic() + max_s
        self.first_after_hold_s: float | None = None  # wall clock of the first message after a hold
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        held = False
        while not self._stop.wait(HEARTBEAT_S) and time.monotonic() < self._deadline:
            if self.hold.is_set():
                held = True
                continue
            if held and self.first_after_hold_s is None:
                self.first_after_hold_s = time.time()
            try:
                self.ws.send(json.dumps({"type": "manual", "surge": 0.6, "yaw": 0.0,
                                         "t_ms": time.monotonic() * 1000.0}))
            except ConnectionClosed:
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.ws.close()


def _thrust_samples(folder: Path) -> list[tuple[float, float, float, str]]:
    """``(wall time s, left N, right N, mode)`` of every recorded control period."""
    samples = []
    for path in sorted((folder / "rec").rglob("*.mcap")):
        for m in iter_messages(path, topics=["/usvdash/thrust"]):
            d = m.json()
            samples.append((m.publish_time_ns / 1e9, d["left_n"], d["right_n"], d["mode"]))
    return sorted(samples)


def test_heartbeats_queued_while_the_server_was_frozen_do_not_count_as_fresh(tmp_path: Path) -> None:
    port = _free_port()
    proc = _start(port, tmp_path)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10.0,
                          headers={"Authorization": f"Bearer {OPERATOR}"}) as op:
            assert op.post("/api/lease").status_code == 200
            driver = Driver(port)
            try:
                time.sleep(2.0)  # driving
                t_stop = time.time()
                os.kill(proc.pid, signal.SIGSTOP)
                time.sleep(2.0)  # the operator goes on sending: 40 messages wait in the socket
                driver.hold.set()
                os.kill(proc.pid, signal.SIGCONT)
                t_cont = time.time()
                time.sleep(0.5)
                driver.hold.clear()
                time.sleep(2.0)
                time.sleep(1.0)
                assert op.get("/api/status").json()["mode"] == "manual"
            finally:
                driver.close()
            t_fresh = driver.first_after_hold_s
            assert t_fresh is not None
            time.sleep(1.5)  # the recorder flushes every 0.5 s
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    samples = _thrust_samples(tmp_path)
    before = [s for s in samples if t_stop - 1.0 <= s[0] < t_stop - 0.1]
    frozen_gap = [s for s in samples if t_cont + 0.05 <= s[0] < t_fresh - 0.02]
    after = [s for s in samples if t_fresh + 0.2 <= s[0] < t_fresh + 1.0]
    assert before and all(s[1] > 0 and s[3] == "manual" for s in before), before[:3]
    assert frozen_gap, "no period recorded between the return and the next message"
    moving = [s for s in frozen_gap if s[1] != 0.0 or s[2] != 0.0]
    assert not moving, f"thrust after the freeze from queued messages: {moving[:3]}"
    assert after and any(s[1] > 0 for s in after), "fresh messages after the freeze drive again"
