"""Foxglove's own code on usvdash's output: every channel accepted, every message valid.

``tools/foxglove-check/check.js`` (node) runs Foxglove Studio's channel parser (``parseChannel`` of
its mcap-support package, taken from the published ``@foxglove/studio-base``) on every channel of a
recording (read with ``@mcap/core``) or of the live server's advertisements (read with
``@foxglove/ws-protocol``'s client over ``foxglove.websocket.v1``, and over ``foxglove.sdk.v1``),
deserialises every message with it, and validates each one with ajv: a ``foxglove.*`` message
against ``@foxglove/schemas``' official JSON schema, the others against their channel's schema.
Every channel present is checked, whoever added it. The checks print their counts (``-s``).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import psutil
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from tests.integration.conftest import OPERATOR, _serve
from tests.integration.operator_session import operate
from usvdash.cli import main
from usvdash.recording import records as R
from usvdash.recording.reader import iter_messages
from usvdash.recording.repair import repair
from usvdash.recording.schemas import NO_RETURN_M

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "tools" / "foxglove-check"
LAYOUT = ROOT / "docs" / "foxglove" / "usvdash-layout.json"
SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
KEEP_IN = {"type": "Polygon", "coordinates": [[[-50, -50], [80, -50], [80, 50], [-50, 50], [-50, -50]]]}


def _node() -> str:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node not found: install Node.js 18 or later (Debian: apt-get install nodejs npm)")
    if not (CHECK / "node_modules" / "@foxglove" / "studio-base").is_dir():
        pytest.skip(f"{CHECK.relative_to(ROOT)}/node_modules missing: run `make foxglove-check` (npm ci there)")
    return node


def _check(*args: str, timeout_s: float = 120) -> dict[str, Any]:
    out = subprocess.run([_node(), str(CHECK / "check.js"), *args], capture_output=True, text=True,
                         timeout=timeout_s, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    report: dict[str, Any] = json.loads(out.stdout)
    return report


def _summary(r: dict[str, Any]) -> str:
    return (f"{r['channels']} channels, rejected {r['rejected']}, {r['messages']} messages, "
            f"{r['parse_errors']} deserialise errors, {r['ajv_errors']} ajv errors")


def _assert_clean(r: dict[str, Any], where: str) -> None:
    """Foxglove accepted every channel and read every message; ajv found nothing."""
    bad = {t: (e["error"], e["errors"]) for t, e in r["topics"].items()
           if not e["accepted"] or e["parse_errors"] or e["ajv_errors"]}
    assert r["rejected"] == [] and r["parse_errors"] == 0 and r["ajv_errors"] == 0, (where, bad)
    assert r["not_official"] == [], (where, {t: e.get("fields_not_official") for t, e in r["topics"].items()})
    assert {t.name for t in R.TOPICS} <= set(r["topics"]), where


def _files(folder: Path) -> list[Path]:
    files = sorted(folder.glob("*.mcap"))
    assert len(files) == 1, files
    return files


def test_a_serve_run_live_and_recorded_passes_foxglove_own_parser(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``serve --foxglove`` with a scripted operator: two independent clients (each subprotocol)
    get every channel's advertisement and messages; then the run's file is checked the same way,
    and the layout against it."""
    _node()
    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")
    gen = _serve(1.0, **{"recording.folder": str(tmp_path), "recording.foxglove": True,
                         "recording.foxglove_port": 0, "pipeline.tracker": "csrt"})
    server = next(gen)
    live: dict[str, dict[str, Any]] = {}
    try:
        loop = server.loop
        deadline = time.monotonic() + 60
        while loop.frame_size() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        url = f"ws://127.0.0.1:{server.app.state.foxglove.port}"

        def client(protocol: str) -> None:
            live[protocol] = _check("live", url, "--subprotocol", protocol, "--seconds", "60", timeout_s=90)

        clients = [threading.Thread(target=client, args=(p,)) for p in SUBPROTOCOLS]
        for t in clients:
            t.start()
        time.sleep(1.0)  # both subscribed before the operator's first command (an event)
        with server.client(OPERATOR) as c:  # a keep-in area set and cleared: /map/areas changes
            assert c.post("/api/lease").status_code == 200
            for body in ({"area": KEEP_IN}, {}):
                assert c.put("/api/keep_in", json=body).status_code == 200
                time.sleep(1.5)  # the recorder polls the status every second
            assert c.delete("/api/lease").status_code == 200
        operate(server.base_url, OPERATOR, 4.0, now_s=loop.backend.now_s)
        for t in clients:
            t.join(100)
    finally:
        with pytest.raises(StopIteration):
            next(gen)
    loop.recorder.close(timeout_s=120)  # serve's stop leaves a busy machine's backlog to the recorder's thread
    stats = loop.recorder.stats()
    print(f"recorder: offered {stats.offered}, dropped {stats.dropped}")
    assert stats.dropped_total <= 0.02 * sum(stats.offered.values())  # the taps keep the recorder's pace
    for protocol in SUBPROTOCOLS:
        r = live[protocol]
        print(f"live {protocol}: {_summary(r)}; client errors {r['client_errors']}")
        assert r["subprotocol"] == protocol and r["client_errors"] == []
        _assert_clean(r, protocol)
        silent = [t for t, e in r["topics"].items() if e["messages"] == 0]
        assert silent == [], f"{protocol}: no message on {silent}"
    [path] = _files(tmp_path)
    [f] = _check("files", str(path), "--layout", str(LAYOUT))["files"]
    print(f"serve file: {_summary(f)}; layout: {f['layout']['panels']} panels, problems {f['layout']['problems']}")
    _assert_clean(f, "serve file")
    assert f["footer"] and f["complete"] and f["read_error"] is None
    assert f["layout"]["problems"] == []
    # /tf and /scene at 10 Hz of the loop's clock
    messages = list(iter_messages(path))
    tel_t_s = [m.json()["t_s"] for m in messages if m.topic == R.TELEMETRY.name]
    n_tf = sum(m.topic == R.TF.name for m in messages)
    rate_hz = n_tf / (tel_t_s[-1] - tel_t_s[0])
    print(f"serve file: /tf at {rate_hz:.2f} Hz of the loop's clock ({n_tf} messages in "
          f"{tel_t_s[-1] - tel_t_s[0]:.1f} s)")
    assert 9.5 <= rate_hz <= 10.5
    assert sum(m.topic == R.SCENE.name for m in messages) == n_tf


def test_a_trial_recording_passes_foxglove_own_parser(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``trial --record``: every channel accepted, every message valid; exactly 10 Hz of /tf and /scene,
    a camera frame with its calibration, and beams with no return out of the 3D panel's way."""
    _node()
    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")
    args = ["trial", "--scenario", "gap", "--sea", "calm", "--controller", "pid", "--tracker", "oracle",
            "--seeds", "1", "--duration-s", "2", "--workers", "1", "--out", str(tmp_path), "--record"]
    assert main(args) == 0
    [path] = _files(tmp_path / "recordings")
    [f] = _check("files", str(path), "--layout", str(LAYOUT))["files"]
    print(f"trial file: {_summary(f)}; frames on /tf {f['frames']}")
    _assert_clean(f, "trial file")
    assert f["footer"] and f["layout"]["problems"] == []
    counts = {t: e["messages"] for t, e in f["topics"].items()}
    assert counts[R.TF.name] == counts[R.SCENE.name] == 20  # 2 s at 10 Hz
    assert counts[R.CALIBRATION.name] == counts[R.IMAGE.name] == 60
    assert set(f["frames"]) == {"world", "usv", "target", "camera"}
    scans = [m.json() for m in iter_messages(path, topics=[R.SCAN.name])]
    ranges = [r for s in scans for r in s["ranges"]]
    hits = [i > 0 for s in scans for i in s["intensities"]]
    assert any(hits) and not all(hits)
    assert all((r == NO_RETURN_M) != hit for r, hit in zip(ranges, hits, strict=True))
    assert min(r for r, hit in zip(ranges, hits, strict=True) if hit) > 0


def test_the_layout_check_finds_a_panel_on_a_missing_topic_or_field(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The layout check can fail: a plot on a field Foxglove does not know, a panel on a topic not recorded."""
    _node()
    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")
    args = ["trial", "--scenario", "line", "--sea", "calm", "--controller", "pid", "--tracker", "oracle",
            "--seeds", "1", "--duration-s", "1", "--workers", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    layout = json.loads(LAYOUT.read_text())
    layout["configById"]["Plot!thrust"]["paths"][0]["value"] = "/usvdash/thrust.left_kn"
    layout["configById"]["RawMessages!status"]["topicPath"] = "/usvdash/nothing"
    bad = tmp_path / "layout.json"
    bad.write_text(json.dumps(layout))
    [f] = _check("files", str(_files(tmp_path / "recordings")[0]), "--layout", str(bad))["files"]
    problems = f["layout"]["problems"]
    assert any("left_kn" in p for p in problems) and any("/usvdash/nothing" in p for p in problems), problems


def test_a_killed_serve_file_is_repaired_with_summary_and_footer(tmp_path: Path) -> None:
    """SIGKILL a ``usvdash serve`` (its whole process group): its file has no footer; ``usvdash
    repair`` writes one with a summary, the same messages as a streamed read of the broken file,
    and Foxglove's parser reads it."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    env = {**os.environ, "USVDASH_RECORDING__ENABLED": "true",
           "USVDASH_API__OPERATOR_TOKENS": json.dumps([OPERATOR])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "usvdash.cli", "serve", "--port", str(port), "--no-viser", "--tracker", "csrt",
         "--sea", "calm", "--record-dir", str(tmp_path / "rec")],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            try:
                status = httpx.get(f"http://127.0.0.1:{port}/api/status",
                                   headers={"Authorization": f"Bearer {OPERATOR}"}, timeout=2).json()
                if (status.get("recording") or {}).get("bytes", 0) > 0 and status["t_s"] > 3.0:
                    break
            except httpx.HTTPError:
                pass
            assert proc.poll() is None, "serve exited"
            time.sleep(0.2)
        time.sleep(1.0)
        children = psutil.Process(proc.pid).children(recursive=True)  # the loop's process, if serve has one
        os.killpg(proc.pid, signal.SIGKILL)  # the whole group at once, as a power loss or the OOM killer
        proc.wait(10)
        _gone, alive = psutil.wait_procs(children, timeout=15)
        assert alive == [], f"serve's children outlived SIGKILL: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    [broken] = _files(tmp_path / "rec")
    streamed = sum(1 for _ in iter_messages(broken))
    with open(broken, "rb") as f, pytest.raises(McapError):  # the indexed reader finds no footer
        make_reader(f).get_summary()
    out = tmp_path / "repaired.mcap"
    assert main(["repair", str(broken), str(out)]) == 0
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == streamed > 0
    assert {c.topic for c in summary.channels.values()} == {t.name for t in R.TOPICS}
    print(f"repair: {streamed} messages streamed from the killed file, {summary.statistics.message_count} "
          f"in the repaired one, {len(summary.chunk_indexes)} chunk indexes")
    if shutil.which("node") and (CHECK / "node_modules").is_dir():
        [r] = _check("files", str(out))["files"]
        assert r["footer"] and r["complete"] and r["messages"] == streamed
        _assert_clean(r, "repaired file")
    # a clean file goes through unchanged in content
    again = repair(out, tmp_path / "again.mcap")
    assert again.complete and again.messages == streamed
