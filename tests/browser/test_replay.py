"""The replay page: a recorded ``serve`` run, played, paused and sought; video and plots jump there.

The recording is a real ``usvdash serve`` on the wall clock, driven by a scripted operator (lease,
pick, teleop, a controller switch, an e-stop and its reset; tests/integration/operator_session.py),
stopped with SIGTERM; then a real ``usvdash replay`` plays it on 127.0.0.1 to Debian's chromium.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.browser.pages import open_dashboard, stats, wait_for
from tests.browser.server import OPERATOR_TOKEN, VIEWER_TOKEN, ScenePool, free_port
from tests.browser.shots import shot
from tests.integration.operator_session import operate
from usvdash.recording.reader import iter_messages, open_recording

pytestmark = pytest.mark.browser

RUN_S = 9.0
"""Wall seconds of operating (the issue's 60 s run, shortened: the same kinds of commands)."""

DURATION_TOLERANCE_S = 1.0
"""How far a replay's duration may exceed its messages' wall times (an offset between two clocks was hours)."""


@dataclass
class Replay:
    base_url: str
    log_path: Path
    recording: Path
    launch_to_exit_s: float
    """Wall seconds from launching the recording server to its exit (longer than the run)."""


def _env() -> dict[str, str]:
    return {**os.environ, "USVDASH_API__OPERATOR_TOKENS": f'["{OPERATOR_TOKEN}"]',
            "USVDASH_API__VIEWER_TOKENS": f'["{VIEWER_TOKEN}"]', "USVDASH_RECORDING__ENABLED": "true"}


def _wait_up(proc: subprocess.Popen[bytes], url: str, log_path: Path) -> None:
    def up() -> bool:
        assert proc.poll() is None, log_path.read_text(errors="replace")
        try:
            return httpx.get(url, headers={"Authorization": f"Bearer {VIEWER_TOKEN}"}, timeout=2).status_code == 200
        except httpx.TransportError:
            return False

    wait_for(f"{url} to answer", up, 60, 0.1)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    proc.terminate()
    try:
        proc.wait(15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def _record_serve_run(folder: Path) -> tuple[Path, float]:
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    log_path = folder / "serve.log"
    with log_path.open("wb") as log:
        t_launch = time.monotonic()
        proc = subprocess.Popen(
            [sys.executable, "-m", "usvdash", "serve", "--host", "127.0.0.1", "--port", str(port), "--no-viser",
             "--tracker", "csrt", "--sea", "calm", "--record-dir", str(folder / "rec")],
            env=_env(), stdout=log, stderr=subprocess.STDOUT)
        try:
            _wait_up(proc, base + "/api/status", log_path)
            operate(base, OPERATOR_TOKEN, RUN_S)
        finally:
            _stop(proc)
        t_exit = time.monotonic()
    assert "Traceback" not in log_path.read_text(errors="replace")
    files = sorted((folder / "rec").glob("*.mcap"))
    assert len(files) == 1, files
    return files[0], t_exit - t_launch


@pytest.fixture(scope="module")
def replay(tmp_path_factory: pytest.TempPathFactory, scene_pool: ScenePool) -> Iterator[Replay]:
    scene_pool.drop()  # one server at a time on the shared cores
    folder = tmp_path_factory.mktemp("replay")
    path, launch_to_exit_s = _record_serve_run(folder)
    port = free_port()
    log_path = folder / "replay.log"
    with log_path.open("wb") as log:
        proc = subprocess.Popen([sys.executable, "-m", "usvdash", "replay", str(path), "--port", str(port)],
                                env=_env(), stdout=log, stderr=subprocess.STDOUT)
        base = f"http://127.0.0.1:{port}"
        try:
            _wait_up(proc, base + "/api/replay", log_path)
            yield Replay(base, log_path, path, launch_to_exit_s)
        finally:
            _stop(proc)


class _Url:
    def __init__(self, base_url: str) -> None:
        self.base_url = base_url


def _rewind(replay: Replay) -> None:
    """From the start at half speed: a 9 s recording would otherwise have played to its end while a
    page opens on the loaded cores (an ended replay shows one frame)."""
    r = httpx.put(replay.base_url + "/api/replay", json={"seek_s": 0.0, "playing": True, "speed": 0.5},
                  headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"}, timeout=5)
    assert r.status_code == 200, r.text


def _replay(page: Any) -> dict[str, Any]:
    state: dict[str, Any] = page.evaluate("() => window.__usvdashReplay")
    return state


def test_a_serve_run_replays_as_long_as_it_ran(replay: Replay) -> None:
    """One clock: the file's timeline is the run's wall time (the messages' publish times), not the
    hours a second clock in the supervisor's events used to add."""
    messages = list(iter_messages(replay.recording))
    log_ns = [m.log_time_ns for m in messages]
    wall_ns = [m.publish_time_ns for m in messages]
    duration_s = (max(log_ns) - min(log_ns)) / 1e9
    wall_s = (max(wall_ns) - min(wall_ns)) / 1e9
    print(f"replay duration {duration_s:.2f} s, wall time of the run {wall_s:.2f} s")
    # never longer than the run (a second clock added hours); that the simulator's clock keeps up
    # with the wall's is tests/unit/test_loop_threads.py's, on an injected clock
    assert 0.0 < duration_s <= wall_s + DURATION_TOLERANCE_S
    assert duration_s < replay.launch_to_exit_s
    state = httpx.get(replay.base_url + "/api/replay", headers={"Authorization": f"Bearer {VIEWER_TOKEN}"}).json()
    assert abs(state["duration_s"] - duration_s) < 0.1


def test_play_pause_and_seek_move_video_and_plots(browser: Any, replay: Replay) -> None:
    recording = open_recording(replay.recording)
    _rewind(replay)
    page = open_dashboard(browser, _Url(replay.base_url), OPERATOR_TOKEN)  # type: ignore[arg-type]
    try:
        page.wait_for_selector("#replay-bar", state="visible", timeout=10_000)
        duration = _replay(page)["state"]["duration_s"]
        assert duration > RUN_S * 0.9
        # playing: the video's time advances
        t0 = stats(page)["lastMeta"]["t_s"]
        wait_for("the video to advance while playing", lambda: stats(page)["lastMeta"]["t_s"] > t0 + 0.5, 10)
        # pause: the video stops where it is
        page.click("#replay-play")
        wait_for("the pause", lambda: _replay(page)["state"]["playing"] is False, 5)
        assert page.text_content("#replay-play") == "Play"
        time.sleep(0.3)
        held = stats(page)["lastMeta"]["t_s"]
        time.sleep(1.0)
        assert stats(page)["lastMeta"]["t_s"] == held
        # seek to the middle: video and plots jump there, and stay (paused)
        middle = round(duration / 2, 2)
        page.eval_on_selector("#replay-seek", """(el, v) => { el.value = String(v);
            el.dispatchEvent(new Event('input')); el.dispatchEvent(new Event('change')); }""", middle)
        # the recorded frame at or before the middle (a busy machine's camera leaves gaps)
        frame_t = recording.frames[recording.frame_index_at(middle)].t_s
        assert middle - 1.0 < frame_t <= middle
        seen: list[Any] = []

        def at_frame() -> bool:
            seen[:] = [stats(page)["lastMeta"]["t_s"], _replay(page)["state"]]
            return bool(abs(seen[0] - frame_t) < 1e-3)

        try:
            wait_for("the video at the middle", at_frame, 10)
        except AssertionError as exc:
            raise AssertionError(f"{exc}: frame at {frame_t:.3f} s; video at, replay state: {seen}") from None
        wait_for("the plots at the middle",
                 lambda: (_replay(page).get("plotT") or -1) > middle - 0.2
                 and abs(page.evaluate("() => window.__usvdash.lastTelemetryT") - middle) < 0.2, 10)
        t_plot = page.evaluate("() => window.__usvdash.plots.t")
        assert len(t_plot) > 100, len(t_plot)  # the history before the middle, refilled from the recording
        assert t_plot[0] < 1.0  # ... from the start of the run (under the plots' minute)
        assert t_plot[-1] <= middle + 0.2
        assert abs(_replay(page)["state"]["t_s"] - middle) < 0.05
        # play again: on from the middle
        page.click("#replay-play")
        wait_for("playing on from the middle", lambda: stats(page)["lastMeta"]["t_s"] > middle + 0.5, 10)
        # a replay takes no commands
        r = page.evaluate("""async () => (await fetch('/api/arm', {method: 'POST'})).status""")
        assert r in (409, 422)
    finally:
        page.context.close()


def test_the_page_says_replay_and_offers_no_commands_nor_tracebacks(browser: Any, replay: Replay) -> None:
    _rewind(replay)
    page = open_dashboard(browser, _Url(replay.base_url), OPERATOR_TOKEN)  # type: ignore[arg-type]
    try:
        for opened in range(2):  # the page as first opened, then reloaded: its sockets reconnect
            page.wait_for_selector("#replay-bar", state="visible", timeout=10_000)
            wait_for("the replay role", lambda: "replay" in (page.text_content("#role") or ""), 10)
            assert page.is_visible(".replay-badge") and page.text_content(".replay-badge") == "REPLAY"
            assert not page.is_visible("#link-control")  # no control link, so no red "control down"
            for button in ("#lease-btn", "#arm-btn", "#disarm-btn", "#reset-btn", "#estop-btn",
                           "#clear-target-btn", "#tracker-select", "#controller-select"):
                assert page.is_disabled(button), f"{button} is enabled on a replay"
            assert not page.is_visible("#estop-btn")
            assert "replay" in (page.get_attribute("#lease-btn", "title") or "")
            hint = page.text_content("#video-hint") or ""
            assert "drag a box" not in hint and "replay" in hint
            assert not page.is_visible("#sim-panel") and not page.is_visible("#commands-panel")
            time.sleep(3.0)  # open a while: polls, telemetry and status go on
            if opened == 0:
                shot(page, "replay-page")
                _rewind(replay)
                page.reload()
                page.wait_for_selector("#dashboard", state="visible", timeout=10_000)
                wait_for("frames after the reload", lambda: stats(page)["framesShown"] >= 1, 20)
        assert page.evaluate("() => window.__usvdash.heartbeatsSent") == 0
    finally:
        page.context.close()
    time.sleep(0.5)  # the closed sockets' ends reach the server's log
    log = replay.log_path.read_text(errors="replace")
    assert "Traceback" not in log, log[-3000:]
    assert "ReadOnlyReplay" not in log, log[-3000:]


def test_the_recording_has_the_charts_map_topics_for_foxglove(replay: Replay) -> None:
    """``/map/usv`` (foxglove.LocationFix) is the recorded boat round the simulator's datum, and
    ``/map/areas`` (foxglove.GeoJSON) a FeatureCollection (docs/recording.md)."""
    import json
    import math

    from usvdash.config import Settings
    from usvdash.mavlink.frames import latlon_to_local_enu

    datum = Settings().sim.datum_latlon_deg
    fixes = [m.json() for m in iter_messages(replay.recording, ["/map/usv"])]
    telemetry = [m.json() for m in iter_messages(replay.recording, ["/usvdash/telemetry"])]
    areas = [m.json() for m in iter_messages(replay.recording, ["/map/areas"])]
    assert len(fixes) > 10 and areas, (len(fixes), len(areas))
    assert json.loads(areas[-1]["geojson"])["type"] == "FeatureCollection"
    x, y = latlon_to_local_enu(fixes[-1]["latitude"], fixes[-1]["longitude"], *datum)
    # the boat's last fix is where one of the last telemetry messages put it (within a scene period)
    near = min(math.dist((x, y), (t["usv"]["x_m"], t["usv"]["y_m"])) for t in telemetry[-40:] if t["usv"])
    assert near < 0.5, near


def test_the_chart_draws_the_recorded_boat_in_a_replay(browser: Any, replay: Replay) -> None:
    _rewind(replay)
    page = open_dashboard(browser, _Url(replay.base_url), OPERATOR_TOKEN)  # type: ignore[arg-type]
    try:
        page.locator("#chart-summary").scroll_into_view_if_needed()
        page.click("#chart-summary")
        first = wait_for("the chart to draw the recorded boat", lambda: (c := page.evaluate(
            "() => JSON.parse(JSON.stringify(window.__usvdash.chart))"))["draws"] > 0 and c["usv"] and c, 15)
        assert first["crs"] == "local" and page.locator("#chart .chart-usv").count() == 1
        later = wait_for("the recorded trail to grow", lambda: (c := page.evaluate(
            "() => JSON.parse(JSON.stringify(window.__usvdash.chart))"))["trail"] > first["trail"] and c, 15)
        assert later["trail"] >= 2 and page.locator("#chart .chart-trail").count() == 1
        shot(page, "replay-chart")
    finally:
        page.context.close()
