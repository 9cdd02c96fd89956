"""Ctrl-C stops ``usvdash serve`` and ``usvdash replay`` cleanly, also with a browser logged in.

Real processes: the command in a subprocess on 127.0.0.1, Debian's chromium logged in through the
page (video, telemetry and control sockets open), then SIGINT. The stop is bounded by construction
(usvdash/api/server.py: every stage has its own deadline, issue 26's 2 s in all); how long it takes
on a machine is bench/bench_shutdown.py's figure, not an assertion here. A second SIGINT while
stopping must not print a traceback, and the stop must zero thrust and finish the recording (read
back here).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.browser.pages import open_dashboard
from tests.browser.server import (
    OPERATOR_TOKEN,
    VIEWER_TOKEN,
    free_port,
    start_server,
)
from tests.integration.test_recording_replay import record_sim_run
from tests.waiting import wait_for

pytestmark = pytest.mark.browser

# Issue 26 asks a stop to end every socket task and exit within 2 s: these tests check that the
# stop is clean (exit 0, nothing left behind, the recording complete, the last thrust zero) within a
# bounded wait; bench/bench_shutdown.py measures how long it takes on the machine at hand.


def _interrupt(proc: subprocess.Popen[bytes], *, twice: bool = False) -> float:
    """SIGINT (and, with ``twice``, a second one 0.2 s later); seconds from the first to the exit."""
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    if twice:
        time.sleep(0.2)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
        raise AssertionError("still running 30 s after SIGINT") from None
    return time.monotonic() - t0


def _logged_in_page(browser: Any, base_url: str) -> Any:
    class _Url:
        def __init__(self, url: str) -> None:
            self.base_url = url

    return open_dashboard(browser, _Url(base_url), OPERATOR_TOKEN)  # type: ignore[arg-type]


def _logged_in_replay_page(browser: Any, base_url: str) -> Any:
    """Logged in, the replay bar and a first frame shown (a replay may be paused: no stream of frames)."""
    page = browser.new_context(viewport={"width": 1280, "height": 800}).new_page()
    page.goto(base_url + "/")
    page.fill("#token-input", OPERATOR_TOKEN)
    page.click("#login-btn")
    page.wait_for_selector("#replay-bar", state="visible", timeout=30_000)
    page.wait_for_function("() => window.__usvdash && window.__usvdash.framesShown >= 1", timeout=30_000)
    return page


def _assert_clean(log: str) -> None:
    for bad in ("Traceback", "CancelledError", "Exception in ASGI", "Waiting for"):
        assert bad not in log, f"{bad!r} in the log:\n{log[-3000:]}"


@pytest.mark.parametrize("twice", [False, True], ids=["one-sigint", "two-sigints"])
def test_serve_with_a_browser_logged_in_exits_0_on_sigint(
        browser: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, twice: bool) -> None:
    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")  # tests/conftest.py switches it off
    srv = start_server(tmp_path, 1.0, ["--tracker", "csrt", "--record-dir", str(tmp_path / "rec")])
    try:
        page = _logged_in_page(browser, srv.base_url)
        assert srv.operator.post("/api/lease").status_code == 200  # the page's control socket stays open
        assert srv.status()["recording"]["messages"] > 0
        elapsed_s = _interrupt(srv.proc, twice=twice)
        page.context.close()
    finally:
        if srv.proc.poll() is None:
            srv.proc.kill()
        srv.log_file.close()
    log = srv.log_tail(20000)
    print(f"serve stopped {elapsed_s:.2f} s after SIGINT ({'two SIGINTs' if twice else 'one'})")
    assert srv.proc.returncode == 0, log
    _assert_clean(log)
    assert "usvdash: stopped" in log
    # the recording was finished (summary written), not cut short
    from usvdash.recording.reader import open_recording

    files = sorted((tmp_path / "rec").glob("*.mcap"))
    assert len(files) == 1
    assert open_recording(files[0]).complete


class _Flood:
    """Load while the server stops: a viewer flooding ``/ws/video?ack=1`` with acks (reconnecting
    when closed) and the lease holder driving by hand on ``/ws/control`` at 20 Hz; bounded in count
    and time."""

    def __init__(self, srv: Any) -> None:
        self.srv, self.acks, self.manual = srv, 0, 0
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._acks, daemon=True),
                         threading.Thread(target=self._drive, daemon=True)]
        for t in self._threads:
            t.start()

    def _ws(self, path: str, token: str) -> Any:
        from websockets.sync.client import connect

        return connect(self.srv.base_url.replace("http", "ws") + path,
                       additional_headers={"Authorization": f"Bearer {token}"}, open_timeout=5)

    def _acks(self) -> None:
        deadline = time.monotonic() + 60
        while not self._stop.is_set() and time.monotonic() < deadline and self.acks < 2_000_000:
            try:
                with self._ws("/ws/video?ack=1", VIEWER_TOKEN) as ws:
                    while not self._stop.is_set() and time.monotonic() < deadline:
                        ws.send('{"type":"ack","seq":1}')
                        self.acks += 1
            except Exception:  # closed by the server (a limit, or its stop): connect again
                time.sleep(0.01)

    def _drive(self) -> None:
        deadline = time.monotonic() + 60
        try:
            with self._ws("/ws/control", OPERATOR_TOKEN) as ws:
                while not self._stop.wait(0.05) and time.monotonic() < deadline:
                    ws.send('{"type":"manual","surge":0.6,"yaw":0.0}')
                    self.manual += 1
        except Exception:  # the server stopped
            return

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(5)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_serve_exits_0_during_an_ack_flood_with_zero_thrust_sent_last(
        browser: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, sig: signal.Signals) -> None:
    """Issue 27: SIGTERM hung forever after an ack flood. Here the flood, a logged-in page and a
    boat driven by hand are all live when the signal comes; the loop (its own process) records
    every thrust it sent, so the recording's last one is the last sent."""
    from usvdash.recording import records as R
    from usvdash.recording.reader import open_recording

    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")
    srv = start_server(tmp_path, 1.0, ["--tracker", "csrt", "--record-dir", str(tmp_path / "rec")])
    flood = None
    try:
        page = _logged_in_page(browser, srv.base_url)
        assert srv.operator.post("/api/lease").status_code == 200
        flood = _Flood(srv)
        wait_for("the manual drive at the thrusters", lambda: abs(srv.status()["thrust"]["left_n"]) >= 0.1, 20, 0.1)
        time.sleep(1.0)  # the flood at full speed
        acks_before = flood.acks
        t0 = time.monotonic()
        srv.proc.send_signal(sig)
        try:
            srv.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            srv.proc.kill()
            raise AssertionError("still running 30 s after the signal") from None
        elapsed_s = time.monotonic() - t0
        flood.stop()
        page.context.close()
    finally:
        if flood is not None:
            flood.stop()
        if srv.proc.poll() is None:
            srv.proc.kill()
        srv.log_file.close()
    log = srv.log_tail(20000)
    print(f"serve stopped {elapsed_s:.2f} s after {sig.name} during a flood of {acks_before} acks")
    assert acks_before > 100, "the flood ran"
    assert srv.proc.returncode == 0, log
    _assert_clean(log)
    files = sorted((tmp_path / "rec").glob("*.mcap"))
    assert len(files) == 1
    recording = open_recording(files[0])
    assert recording.complete
    # driving was seen on the status above (the recorder may drop periods on a busy machine,
    # counted in its stats); what it wrote last is what the loop sent last: zero
    thrust = [(r["left_n"], r["right_n"]) for _, r in recording.series[R.THRUST.name]]
    assert thrust and thrust[-1] == (0.0, 0.0), thrust[-10:]


def test_replay_with_a_browser_logged_in_exits_0_on_sigint(browser: Any, tmp_path: Path) -> None:
    path = record_sim_run(tmp_path, "csrt", 10.0, pick=False)
    port = free_port()
    env = {**os.environ, "USVDASH_API__OPERATOR_TOKENS": f'["{OPERATOR_TOKEN}"]',
           "USVDASH_API__VIEWER_TOKENS": f'["{VIEWER_TOKEN}"]'}
    log_path = tmp_path / "replay.log"
    with log_path.open("wb") as log_file:
        proc = subprocess.Popen([sys.executable, "-m", "usvdash", "replay", str(path), "--port", str(port)],
                                env=env, stdout=log_file, stderr=subprocess.STDOUT)
        base = f"http://127.0.0.1:{port}"
        try:
            def up() -> bool:
                assert proc.poll() is None, log_path.read_text()
                try:
                    return httpx.get(base + "/api/replay", headers={"Authorization": f"Bearer {VIEWER_TOKEN}"},
                                     timeout=2).status_code == 200
                except httpx.TransportError:
                    return False

            wait_for("usvdash replay to answer", up, 60, 0.2)
            page = _logged_in_replay_page(browser, base)
            # paused: no new frame or telemetry, so a socket handler waiting on the bus hears nothing
            r = httpx.put(base + "/api/replay", json={"playing": False},
                          headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"}, timeout=5)
            assert r.status_code == 200, r.text
            time.sleep(0.5)
            elapsed_s = _interrupt(proc)
            page.context.close()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)
    log = log_path.read_text(errors="replace")
    print(f"replay stopped {elapsed_s:.2f} s after SIGINT")
    assert proc.returncode == 0, log
    _assert_clean(log)


def test_serve_with_a_missing_video_says_so_in_one_line_before_any_token(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("USVDASH_API__")}
    proc = subprocess.run([sys.executable, "-m", "usvdash", "serve", "--video", "/nonexistent/clip.mp4",
                           "--no-viser", "--port", str(free_port())],
                          capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stdout == ""  # no token, no "dashboard at"
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "pipeline.source_params.device" in lines[0] and "/nonexistent/clip.mp4" in lines[0]
    assert "Traceback" not in proc.stderr and "token" not in proc.stderr
