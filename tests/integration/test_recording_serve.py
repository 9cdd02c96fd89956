"""Recording a real ``serve`` run: read back with the ``mcap`` library; a SIGKILL loses <= 1 s.

The 30 s run is 30 s of the loop's clock at ``sim_speed`` 3 (about 10 s of wall time); counts are
compared with what the loop published on its bus, time stamps with each other, never with the
wall clock's rate. A 60 s run on the wall clock with a scripted operator (a pick, arming, teleop,
an e-stop and its reset, controller switches) has every record on the loop's one clock, a
timeline within 1 s of the run's wall time, and replays as long (the suite's only long test: small
frames at 10 fps and a few LiDAR beams keep it cheap).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader

from tests.integration.conftest import OPERATOR, _serve
from tests.integration.operator_session import operate
from usvdash.recording import records as R
from usvdash.recording.reader import Message, iter_messages

pytestmark = pytest.mark.slow

RUN_S = 30.0


def test_a_30_s_serve_run_reads_back_with_every_topic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")  # tests/conftest.py switches it off
    gen = _serve(3.0, **{"recording.folder": str(tmp_path), "pipeline.tracker": "csrt"})
    server = next(gen)
    try:
        loop = server.loop
        with server.client(OPERATOR) as c:
            deadline = time.monotonic() + 60
            while loop.frame_size() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            truth = loop.truth()
            assert c.post("/api/lease").status_code == 200
            box = truth.get("box")
            if box is not None:  # a target pick, so boxes and events are recorded too
                w, h = loop.frame_size()
                x, y, bw, bh = box
                r = c.post("/api/target", json={"x0": x / w, "y0": y / h, "x1": (x + bw) / w,
                                                "y1": (y + bh) / h})
                assert r.status_code == 200, r.text
            t_end = loop.backend.now_s() + RUN_S
            while loop.backend.now_s() < t_end and time.monotonic() < deadline + 120:
                time.sleep(0.1)
            status = c.get("/api/status").json()
            assert status["recording"]["messages"] > 0
            assert status["recording"]["error"] is None
    finally:
        with pytest.raises(StopIteration):
            next(gen)  # stops uvicorn, the loop and the recorder (the file is finished)
    # what the loop published on its bus over the whole run (the loop has stopped)
    published = {R.IMAGE.name: loop.bus.version("video"), R.TELEMETRY.name: loop.bus.version("telemetry")}
    stats = loop.recorder.stats()
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 1
    with open(files[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {ch.topic for ch in summary.channels.values()}
        assert topics == {t.name for t in R.TOPICS}
        schemas = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
        assert schemas[R.IMAGE.name] == "foxglove.CompressedImage"
        assert schemas[R.ANNOTATIONS.name] == "foxglove.ImageAnnotations"
        counts: dict[str, int] = {}
        stamps: list[int] = []
        header_stamps: list[int] = []
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == R.IMAGE.name:
                stamps.append(message.log_time)
                ts = json.loads(message.data)["timestamp"]
                header_stamps.append(ts["sec"] * 1_000_000_000 + ts["nsec"])
    for topic, n_published in published.items():
        assert n_published > 0
        assert abs(counts[topic] - n_published) <= 0.02 * n_published, (topic, counts[topic], n_published)
    assert counts[R.IMAGE.name] == counts[R.ANNOTATIONS.name] == counts[R.FRAME.name]
    assert counts[R.NAV.name] == counts[R.THRUST.name] == counts[R.TELEMETRY.name]
    assert counts.get(R.STATUS.name, 0) >= 3
    assert counts.get(R.EVENTS.name, 0) >= 1  # at least the lease taken
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False)), "frame stamps not increasing"
    assert header_stamps == stamps
    span_s = (stamps[-1] - stamps[0]) / 1e9
    assert span_s >= RUN_S * 0.95
    assert stats.dropped_total == 0 or stats.dropped_total <= 0.02 * sum(stats.offered.values())


CLOCK_RUN_S = 20.0
"""Wall seconds of operating: every command of the session at least once."""
ONE_CLOCK_TOLERANCE_S = 1.0
"""How far the recording's time span may exceed its messages' wall times (an offset between two
clocks was hours)."""
STAMP_TOLERANCE_NS = 2_000_000
"""The status' ``t_s`` is rounded to the millisecond; every other stamp is exact."""
CHEAP = {"sim.camera.width_px": 160, "sim.camera.height_px": 120, "sim.camera.fps": 10.0, "sim.lidar.beams": 16}
"""Small frames, few beams: the same loop and commands at a fraction of the load."""


def _offset_ns(m: Message) -> int | None:
    """Log time minus the message's own stamp on the loop's clock (``t_s``); None for a Foxglove
    message (no ``t_s``), whose header stamp must be its log time."""
    body = m.json()
    if "t_s" in body:
        return m.log_time_ns - int(round(float(body["t_s"]) * 1e9))
    if set(body) == {"geojson"}:  # foxglove.GeoJSON (the keep-in areas) has no stamp of its own
        return None
    items = [body] if "timestamp" in body else [
        x for key in ("transforms", "entities", "points", "texts", "circles") for x in body.get(key, [])]
    assert items or "points" in body, f"{m.topic}: a record with no stamp: {sorted(body)}"
    for item in items:  # an image annotation with no box has nothing to stamp
        ts = item["timestamp"]
        header_ns = int(ts["sec"]) * 1_000_000_000 + int(ts["nsec"])
        assert header_ns == m.log_time_ns, f"{m.topic}: header {header_ns} != log time {m.log_time_ns}"
    return None


def test_a_serve_run_with_commands_is_on_one_clock_and_replays_as_long(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Operator commands, arming, an e-stop and controller switches: the supervisor's events, the
    operator's commands, frames, navigation, thrust, telemetry and status share one clock (one
    offset between ``t_s`` and the log time for the whole file); the timeline is no longer than the
    wall times the messages were handed over at, not hours; the replay player's duration is that
    span. (That the simulator's clock keeps up with the wall's is tests/unit/test_loop_threads.py's,
    on an injected clock: a test cannot assume this machine's speed.)"""
    from usvdash.recording.player import ReplayPlayer

    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")
    gen = _serve(1.0, **{"recording.folder": str(tmp_path), "pipeline.tracker": "csrt", **CHEAP})
    server = next(gen)
    try:
        loop = server.loop
        deadline = time.monotonic() + 60
        while loop.frame_size() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        sent = operate(server.base_url, OPERATOR, CLOCK_RUN_S, width_px=160, height_px=120)
    finally:
        with pytest.raises(StopIteration):
            next(gen)
    assert "ws estop" in sent and sent.count("PUT /api/selection") == 2
    assert "POST /api/arm" in sent, sent
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 1
    messages = list(iter_messages(files[0]))
    texts = [m.json()["text"] for m in messages if m.topic == R.EVENTS.name]
    assert any("E-STOP" in t for t in texts) and any("took the control lease" in t for t in texts), texts
    assert any("switch_controller" in t for t in texts) and any(": arm" in t for t in texts), texts
    offsets: dict[str, list[int]] = {}
    for m in messages:
        offset = _offset_ns(m)
        if offset is not None:
            offsets.setdefault(m.topic, []).append(offset)
    assert set(offsets) >= {R.EVENTS.name, R.FRAME.name, R.NAV.name, R.THRUST.name, R.STATUS.name}
    reference = offsets[R.THRUST.name][0]
    for topic, values in offsets.items():
        worst = max(abs(v - reference) for v in values)
        assert worst <= STAMP_TOLERANCE_NS, f"{topic}: a stamp {worst / 1e9:.3f} s off the loop's clock"
    log_ns = [m.log_time_ns for m in messages]
    wall_ns = [m.publish_time_ns for m in messages]  # the wall clock when the loop handed each over
    span_s = (max(log_ns) - min(log_ns)) / 1e9
    wall_s = (max(wall_ns) - min(wall_ns)) / 1e9
    duration_s = ReplayPlayer(files[0]).replay_state()["duration_s"]
    print(f"{CLOCK_RUN_S:.0f} s run: recording spans {span_s:.3f} s, its messages' wall times {wall_s:.3f} s;"
          f" replay duration {duration_s:.3f} s")
    assert 0.0 < span_s <= wall_s + ONE_CLOCK_TOLERANCE_S, (span_s, wall_s)
    assert duration_s == pytest.approx(span_s, abs=0.001)  # replay_state rounds to the millisecond


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_run_killed_with_sigkill_leaves_a_readable_file(tmp_path: Path) -> None:
    port = _free_port()
    env = {**os.environ, "USVDASH_RECORDING__ENABLED": "true",
           "USVDASH_API__OPERATOR_TOKENS": json.dumps([OPERATOR])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "usvdash.cli", "serve", "--port", str(port), "--no-viser",
         "--tracker", "csrt", "--sea", "calm", "--record-dir", str(tmp_path)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        status = None
        while time.monotonic() < deadline:  # up, recording, and a few seconds of it written
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/api/status",
                              headers={"Authorization": f"Bearer {OPERATOR}"}, timeout=2)
                status = r.json()
                if (status.get("recording") or {}).get("bytes", 0) > 0 and status["t_s"] > 4.0:
                    break
            except httpx.HTTPError:
                pass
            assert proc.poll() is None, "serve exited"
            time.sleep(0.2)
        assert status is not None and status["recording"]["bytes"] > 0
        seen_s = status["t_s"]  # the loop's clock, as every message's t_s
        time.sleep(1.0)  # two of the recorder's 0.5 s flushes
        # both processes at once (the loop's own process writes the file; alone, a killed web
        # server lets the loop finish it: tests/integration/test_loop_process.py)
        for child in psutil.Process(proc.pid).children():
            child.kill()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 1
    # usvdash's reader (on the mcap library's stream reader) stops at the torn tail
    messages = list(iter_messages(files[0]))
    last_s = max(float(m.json()["t_s"]) for m in messages if m.topic == R.THRUST.name)
    print(f"SIGKILL: the newest thrust read back is at t = {last_s:.3f} s; the last status before the"
          f" pause said {seen_s:.3f} s")
    assert last_s >= seen_s, "what was recorded before the pause did not reach the file"
    topics = {m.topic for m in messages}
    assert {R.IMAGE.name, R.FRAME.name, R.NAV.name, R.THRUST.name, R.TELEMETRY.name} <= topics
    # the mcap library's own non-seeking reader reads the same messages before the torn tail
    n = 0
    with open(files[0], "rb") as f:
        try:
            for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                n += 1
        except EndOfFile:
            pass
    assert n == len(messages)
