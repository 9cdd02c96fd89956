"""The replay page: open a recording, play, pause, seek to the middle; video and plots jump there.

The recording is made like a trial (the loop stepped on the simulator's clock), then played by a
real ``usvdash replay`` on 127.0.0.1 and driven through Debian's chromium.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from tests.browser.pages import open_dashboard, stats, wait_for
from tests.browser.server import OPERATOR_TOKEN, VIEWER_TOKEN, ScenePool, free_port
from tests.integration.test_recording_replay import record_sim_run

pytestmark = pytest.mark.browser

DURATION_S = 10.0


@pytest.fixture(scope="module")
def replay_url(tmp_path_factory: pytest.TempPathFactory, scene_pool: ScenePool) -> Iterator[str]:
    scene_pool.drop()  # one server at a time on the shared cores
    folder = tmp_path_factory.mktemp("replay")
    path = record_sim_run(folder, "csrt", DURATION_S, pick=False)
    port = free_port()
    env = {**os.environ, "USVDASH_API__OPERATOR_TOKENS": f'["{OPERATOR_TOKEN}"]',
           "USVDASH_API__VIEWER_TOKENS": f'["{VIEWER_TOKEN}"]'}
    log = (folder / "replay.log").open("wb")
    proc = subprocess.Popen([sys.executable, "-m", "usvdash", "replay", str(path), "--port", str(port)],
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None, (folder / "replay.log").read_text()
            try:
                if httpx.get(base + "/api/replay", headers={"Authorization": f"Bearer {VIEWER_TOKEN}"},
                             timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < deadline, "usvdash replay did not start"
            time.sleep(0.2)
        yield base
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()


class _Url:
    def __init__(self, base_url: str) -> None:
        self.base_url = base_url


def _replay(page: Any) -> dict[str, Any]:
    state: dict[str, Any] = page.evaluate("() => window.__usvdashReplay")
    return state


def test_play_pause_and_seek_move_video_and_plots(browser: Any, replay_url: str) -> None:
    page = open_dashboard(browser, _Url(replay_url), OPERATOR_TOKEN)  # type: ignore[arg-type]
    try:
        page.wait_for_selector("#replay-bar", state="visible", timeout=10_000)
        duration = _replay(page)["state"]["duration_s"]
        assert duration > DURATION_S * 0.9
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
        wait_for("the video at the middle", lambda: abs(stats(page)["lastMeta"]["t_s"] - middle) < 0.2, 10)
        wait_for("the plots at the middle",
                 lambda: (_replay(page).get("plotT") or -1) > middle - 0.2
                 and abs(page.evaluate("() => window.__usvdash.lastTelemetryT") - middle) < 0.2, 10)
        n_plot = page.evaluate("() => window.__usvdash.plots.t.length")
        assert n_plot > 100  # the minute before the middle, refilled from the recording
        assert page.evaluate("() => window.__usvdash.plots.t[window.__usvdash.plots.t.length - 1]") <= middle + 0.2
        assert abs(_replay(page)["state"]["t_s"] - middle) < 0.05
        # play again: on from the middle
        page.click("#replay-play")
        wait_for("playing on from the middle", lambda: stats(page)["lastMeta"]["t_s"] > middle + 0.5, 10)
        # a replay takes no commands
        r = page.evaluate("""async () => (await fetch('/api/arm', {method: 'POST'})).status""")
        assert r in (409, 422)
    finally:
        page.context.close()
