"""The issue's Must show, in Debian's chromium against a real ``usvdash serve`` (tests/browser/conftest.py).

Each test opens its own browser context (its own session cookie), so each is a separate operator
or viewer. Every test gets a settled server (disarmed, no e-stop, no target) from the ScenePool;
``boat_server`` also has the target boat near and in view (a new world when it has wandered off).
"""

from __future__ import annotations

import itertools
import statistics
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.browser.pages import (
    lock_on_target,
    on_target,
    open_dashboard,
    stats,
    take_control_and_arm,
    thrust_n,
    wait_for,
)
from tests.browser.server import OPERATOR_TOKEN, VIEWER_TOKEN, ScenePool, Server, start_server, stop_server
from tests.browser.shots import readme_shot, shot
from usvdash.config import load_settings

pytestmark = pytest.mark.browser



def test_estop_zeroes_thrust_within_one_control_period(browser: Any, boat_server: Server) -> None:
    srv = boat_server
    period_s = 1.0 / load_settings().control.rate_hz  # in sim time
    page = open_dashboard(browser, srv, OPERATOR_TOKEN)
    try:
        lock_on_target(page, srv)
        take_control_and_arm(page, srv)
        wait_for("thrust while armed", lambda: thrust_n(srv.status()) > 0.5, 5)
        # While armed: Arm is off and says why; Disarm and E-STOP are on.
        arm = page.locator("#arm-btn")
        page.wait_for_function("() => document.getElementById('arm-btn').disabled", timeout=3000)
        assert arm.get_attribute("title") == "already armed"
        assert page.locator("#disarm-btn").is_enabled() and page.locator("#estop-btn").is_enabled()
        assert page.locator("#reset-btn").is_disabled()
        shot(page, "arm_disabled_while_armed")
        # Sample the status as fast as HTTP allows from before the click to 1 s after it.
        samples: list[dict] = []
        stop = threading.Event()

        def poll() -> None:
            with httpx.Client(base_url=srv.base_url, headers=dict(srv.operator.headers), timeout=5) as c:
                while not stop.is_set():
                    samples.append(c.get("/api/status").json())

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()
        try:
            time.sleep(0.2)
            with page.expect_response("**/api/estop") as resp:
                page.click("#estop-btn")
            assert resp.value.status == 200
            time.sleep(1.0)
        finally:
            stop.set()
            poller.join(timeout=5)
        # The latch is set no later than the first sample that shows it, nor than the REST answer (the
        # page sends the e-stop on its WebSocket before the REST call; under load the poller may see it
        # only after the answer); every sample more than one control period after that must show zero.
        answer = resp.value.json()
        assert answer["estop"] is True
        latched_t_s = min([s["t_s"] for s in samples if s["estop"]] + [answer["t_s"]])
        late = [s for s in samples if s["t_s"] > latched_t_s + period_s + 1e-6]
        assert late, "no status sample after one control period"
        bad = [s for s in late if thrust_n(s) != 0.0]
        assert not bad, f"thrust still on {bad[0]['t_s'] - latched_t_s:.3f} s after E-STOP: {bad[0]['thrust']}"
        zero = next(s for s in samples if s["estop"] and thrust_n(s) == 0.0)
        print(f"E-STOP: first zero-thrust sample {zero['t_s'] - latched_t_s:+.3f} s (sim) after the latch was "
              f"first seen; period {period_s:.3f} s; {len(samples)} samples, median gap "
              f"{statistics.median(b['t_s'] - a['t_s'] for a, b in itertools.pairwise(samples)) * 1000:.0f} ms")
        assert all(s["estop"] and s["mode"] == "estop" for s in late)
        page.wait_for_function("() => document.getElementById('status-mode').textContent === 'e-stop'", timeout=3000)
        # Latched: Arm is off with the reason as its title, Reset E-STOP is on; the server refuses too.
        page.wait_for_function("() => document.getElementById('arm-btn').title.startsWith('E-STOP is latched')",
                               timeout=3000)
        assert arm.is_disabled() and page.locator("#reset-btn").is_enabled()
        assert page.locator("#disarm-btn").is_disabled()  # the e-stop disarmed the boat
        shot(page, "arm_disabled_while_estopped")
        r = srv.operator.post("/api/arm")
        assert r.status_code == 409 and "stop" in r.json()["detail"].lower(), r.text
        assert srv.status()["estop"]
        page.click("#reset-btn")  # confirm() is accepted by the dialog handler
        wait_for("the latch cleared", lambda: not srv.status()["estop"], 3)
        assert not srv.status()["armed"], "reset must leave the boat disarmed"
    finally:
        page.context.close()


def test_closing_the_operator_tab_zeroes_thrust(browser: Any, boat_server: Server) -> None:
    """The loop zeroes thrust at the first period after the holder's link closes (on its own clock:
    tests/unit/test_supervisor.py); here the browser's close reaches it and the status says why."""
    srv = boat_server
    page = open_dashboard(browser, srv, OPERATOR_TOKEN)
    context = page.context
    try:
        lock_on_target(page, srv)
        take_control_and_arm(page, srv)
        wait_for("thrust while armed", lambda: thrust_n(srv.status()) > 0.5, 5)
        page.close()

        def stopped() -> dict[str, Any] | None:
            status = srv.status()
            return status if thrust_n(status) == 0.0 else None

        status = wait_for("zero thrust after the tab closed", stopped, 5.0, every_s=0.01)
        assert "control link is closed" in (status["reason"] or ""), status
        assert any("closed: thrust zeroed" in text for _, text in status["events"]), status["events"]
    finally:
        context.close()


def test_switching_tracker_and_controller_while_armed_keeps_the_lock(browser: Any, boat_server: Server) -> None:
    srv = boat_server
    page = open_dashboard(browser, srv, OPERATOR_TOKEN)
    try:
        lock_on_target(page, srv)
        take_control_and_arm(page, srv)
        status = srv.status()
        trackers = srv.operator.get("/api/trackers").json()
        ready = [t["name"] for t in trackers if t["ready"] and t["name"] != status["tracker"]]
        preferred = [n for n in ("vittrack", "csrt", "kcf", "mil") if n in ready] or ready
        assert preferred, f"no second ready tracker to switch to: {trackers}"
        controllers = [c["name"] for c in srv.operator.get("/api/controllers").json()]
        other_ctrl = next(c for c in controllers if c != status["controller"])

        page.select_option("#tracker-select", preferred[0])
        wait_for("the tracker switch", lambda: srv.status()["tracker"] == preferred[0], 5)
        page.select_option("#controller-select", other_ctrl)
        wait_for("the controller switch", lambda: srv.status()["controller"] == other_ctrl, 5)
        page.wait_for_timeout(2000)
        s = srv.status()
        assert s["armed"] and s["mode"] == "auto", f"switching dropped autonomy: {s}"
        meta, truth = stats(page)["lastMeta"], srv.truth()
        assert meta["track_state"] == "tracking"
        assert on_target(meta["box"], truth["box"]), (meta, truth)
        assert page.locator("#tracker-select").input_value() == preferred[0]
    finally:
        page.context.close()


def test_login_shows_live_video_plots_and_status(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN)
    try:
        assert page.locator("#role").inner_text().lower() == "operator"
        # Video, plots and telemetry keep coming: counts grow, newer frames replace older ones
        # (how fast depends on the machine, so no rate is asserted here; bench/ measures rates).
        first = stats(page)
        page.wait_for_function(
            """(f) => { const s = window.__usvdash;
                 return s.framesShown >= f.framesShown + 10 && s.lastSeq > f.lastSeq
                   && s.plotUpdates >= f.plotUpdates + 5 && s.telemetryCount >= f.telemetryCount + 5; }""",
            arg=first, timeout=20_000)
        assert page.locator("#status-mode").inner_text() == "idle"
        # The surroundings panel draws the LiDAR's returns (the target boat ahead is within reach)
        # and says what avoidance does; nothing is picked, so nothing is avoided.
        page.wait_for_function(
            "() => { const r = window.__usvdash.radarLast; return r && r.returns > 0; }", timeout=10_000)
        caption = page.locator("#radar-caption").inner_text()
        assert caption.startswith("clear"), caption
        assert page.locator("#status-avoidance").inner_text() == caption
        # Both selects are filled from the API and show what the server runs.
        status = settled.status()
        assert page.locator("#tracker-select").input_value() == status["tracker"]
        assert page.locator("#controller-select").input_value() == status["controller"]
        options = page.eval_on_selector_all(
            "#tracker-select option", "os => os.map(o => ({name: o.value, disabled: o.disabled, title: o.title}))")
        listed = settled.operator.get("/api/trackers").json()
        assert [o["name"] for o in options] == [t["name"] for t in listed] and len(listed) >= 2
        for opt, t in zip(options, listed, strict=True):  # not-ready trackers: disabled, the reason as tooltip
            assert opt["disabled"] == (not t["ready"]), (opt, t)
            if not t["ready"]:
                assert opt["title"] == t["reason"]
        # A click-sized drag (under 0.1 % of the frame) is ignored: no request, a message instead.
        requests: list[str] = []
        page.on("request", lambda r: requests.append(r.url) if "/api/target" in r.url else None)
        bb = page.locator("#video").bounding_box()
        page.mouse.move(bb["x"] + 100, bb["y"] + 100)
        page.mouse.down()
        page.mouse.move(bb["x"] + 110, bb["y"] + 105)
        page.mouse.up()
        page.wait_for_function("() => document.getElementById('message').textContent.includes('0.1%')", timeout=3000)
        assert requests == []
        # The sim environment panel is filled from the server and changes it live.
        env0 = settled.operator.get("/api/sim/environment").json()
        assert page.locator("#sea-state").input_value() == env0["sea_state"]
        try:
            page.select_option("#sea-state", "rough")
            page.locator("#wind-x").fill("3.5")
            wait_for("the new sea state and wind", lambda: (e := settled.operator.get("/api/sim/environment").json())
                     ["sea_state"] == "rough" and e["wind_vector_m_s"][0] == 3.5 and e, 3)
        finally:
            settled.operator.put("/api/sim/environment", json={"sea_state": env0["sea_state"], "wind_m_s": [0, 0]})
    finally:
        page.context.close()


def test_viewer_sees_video_but_cannot_arm(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, VIEWER_TOKEN)
    try:
        assert page.locator("#role").inner_text().lower() == "viewer"
        a = stats(page)["framesShown"]
        page.wait_for_timeout(1000)
        assert stats(page)["framesShown"] > a, "the viewer's video stopped"
        for sel in ("#arm-btn", "#disarm-btn", "#estop-btn", "#reset-btn", "#lease-btn",
                    "#tracker-select", "#controller-select", "#sea-state", "#sim-reset-btn"):
            assert page.locator(sel).is_disabled(), f"{sel} is enabled for a viewer"
        # The server, not just the page, refuses: Arm from the viewer's own session is a 403.
        code = page.evaluate("fetch('/api/arm', {method: 'POST'}).then(r => r.status)")
        assert code == 403
        assert settled.viewer.post("/api/arm").status_code == 403
        assert not settled.status()["armed"]
    finally:
        page.context.close()


def test_restart_scenario_button_sends_the_world_back_to_its_start(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN)
    try:
        wait_for("some sim time", lambda: settled.status()["t_s"] > 1.0, 10)
        before = settled.status()["t_s"]
        with page.expect_response("**/api/sim/reset") as resp:
            page.click("#sim-reset-btn")  # confirm() is accepted by the dialog handler
        assert resp.value.status == 200
        after = settled.status()
        assert after["t_s"] < before and after["mode"] == "idle" and not after["target_selected"]
        page.wait_for_function("() => document.getElementById('message').textContent.includes('restarted')",
                               timeout=3000)
        shown = stats(page)["framesShown"]
        page.wait_for_timeout(800)
        assert stats(page)["framesShown"] > shown, "video stopped after the restart"
    finally:
        page.context.close()


def test_keyboard_teleop_is_a_deadman(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN)
    try:
        page.click("#lease-btn")
        wait_for("the lease", lambda: page.evaluate("window.__usvdash.status.you_hold_lease"), 5)
        page.locator("#video").focus()
        page.keyboard.down("w")
        s = wait_for("manual thrust while W is held", lambda: (x := settled.status())["mode"] == "manual"
                     and thrust_n(x) > 0.5 and x, 3)
        assert s["thrust"]["left_n"] > 0 and s["thrust"]["right_n"] > 0  # W is straight ahead
        before = stats(page)
        page.keyboard.up("w")
        wait_for("thrust to stop after W is released", lambda: thrust_n(settled.status()) == 0.0, 5.0, every_s=0.01)
        page.wait_for_timeout(300)
        after = stats(page)
        # Behaviour, not timing: after the one stop command no manual message followed it (the ones
        # sent while the key-up was on its way from the test to the page do not count).
        assert after["stopsSent"] - before["stopsSent"] == 1, "expected exactly one stop command on release"
        assert after["manualSent"] == after["manualAtLastStop"], "manual messages kept coming after release"
        assert after["heartbeatsSent"] > before["heartbeatsSent"], "no heartbeats after release"
    finally:
        page.context.close()


def test_page_modules_decode_pick_and_gamepad_rules(browser: Any, settled: Server) -> None:
    server = settled
    """The pure rules inside the page's modules, run in chromium on the files the server serves."""
    page = browser.new_page()
    try:
        page.goto(server.base_url + "/")
        out = page.evaluate("""async () => {
            const v = await import('/static/js/video.js');
            const t = await import('/static/js/teleop.js');
            const meta = new TextEncoder().encode(JSON.stringify({seq: 7, box: [1, 2, 3, 4]}));
            const buf = new ArrayBuffer(4 + meta.length + 3);
            new DataView(buf).setUint32(0, meta.length, true);
            new Uint8Array(buf, 4).set(meta);
            new Uint8Array(buf, 4 + meta.length).set([0xff, 0xd8, 0xff]);
            const f = v.decodeFrame(buf);
            return {
                seq: f.meta.seq, box: f.meta.box, jpeg: Array.from(f.jpeg),
                small: v.dragToBox({x: 0.5, y: 0.5}, {x: 0.52, y: 0.54}),
                big: v.dragToBox({x: 0.6, y: 0.7}, {x: 0.4, y: 0.5}),
                clamped: v.dragToBox({x: -0.2, y: 0.1}, {x: 0.3, y: 1.4}),
                rest: t.gamepadCommand([{connected: true, axes: [0.05, -0.1]}]),
                ahead: t.gamepadCommand([{connected: true, axes: [0.0, -0.9]}]),
                left: t.gamepadCommand([null, {connected: true, axes: [-0.5, 0.02]}]),
            };
        }""")
    finally:
        page.close()
    assert out["seq"] == 7 and out["box"] == [1, 2, 3, 4] and out["jpeg"] == [0xFF, 0xD8, 0xFF]
    assert out["small"] is None  # 0.02 x 0.04 = 0.08 % of the frame: a click, not a pick
    assert out["big"] == pytest.approx({"x0": 0.4, "y0": 0.5, "x1": 0.6, "y1": 0.7})
    assert out["clamped"] == pytest.approx({"x0": 0.0, "y0": 0.1, "x1": 0.3, "y1": 1.0})
    assert out["rest"] is None  # inside the dead zone: no manual command, heartbeat only
    assert out["ahead"] == pytest.approx({"surge": 0.9, "yaw": 0.0})
    assert out["left"] == pytest.approx({"surge": 0.0, "yaw": 0.5})  # stick left = positive yaw


def test_page_survives_a_server_restart(browser: Any, settled: Server, scene_pool: ScenePool, tmp_path: Path) -> None:
    """Links go down and retry; sessions live in server memory, so the page asks to log in again."""
    first = settled
    scene_pool.current = None  # this test stops it; the pool adopts the second one
    port = int(first.base_url.rsplit(":", 1)[1])
    page = open_dashboard(browser, first, OPERATOR_TOKEN)
    second = None
    try:
        stop_server(first)
        page.wait_for_function("() => ['video', 'telemetry', 'control'].every("
                               "n => document.getElementById('link-' + n).dataset.state !== 'up')", timeout=5000)
        assert page.locator("#dashboard").is_visible()  # no crash, no blank page while the server is away
        second = start_server(tmp_path, 1.0, port=port)
        page.wait_for_selector("#login", state="visible", timeout=15_000)
        assert "log in again" in page.locator("#message").inner_text()
        page.fill("#token-input", OPERATOR_TOKEN)
        page.click("#login-btn")
        page.wait_for_function("() => window.__usvdash.framesShown >= 5", timeout=15_000)
        page.wait_for_function("() => document.getElementById('link-control').dataset.state === 'up'", timeout=5000)
    finally:
        page.context.close()
        if second is not None:
            scene_pool.adopt(second)


def test_drag_lock_arm_closes_to_standoff(browser: Any, fast_server: Server) -> None:
    srv = fast_server
    standoff_m = load_settings().pipeline.guidance.standoff_m
    page = open_dashboard(browser, srv, OPERATOR_TOKEN)
    try:
        lock_on_target(page, srv)
        start = take_control_and_arm(page, srv)
        start_range_m = srv.truth()["range_m"]
        t0_s = start["t_s"]
        assert start_range_m > standoff_m + 2.0, f"starts at {start_range_m:.1f} m: nothing to close"

        def at_standoff() -> dict | None:
            s, t = srv.status(), srv.truth()
            assert s["t_s"] - t0_s <= 60.0, (
                f"not at {standoff_m} m after 60 s of sim time: range {t['range_m']:.1f} m, status {s}")
            assert s["armed"], f"disarmed on the way: {s}"
            return t if abs(t["range_m"] - standoff_m) <= 1.5 else None

        truth = wait_for("the stand-off distance", at_standoff, 60.0 / srv.sim_speed + 30, every_s=0.2)
        print(f"closed from {start_range_m:.1f} m to {truth['range_m']:.1f} m in "
              f"{srv.status()['t_s'] - t0_s:.1f} s of sim time")
        assert stats(page)["lastMeta"]["track_state"] == "tracking"
        # It holds there (no ramming, no falling back) for a few seconds of sim time.
        held = []
        t_hold = time.monotonic() + 6.0 / srv.sim_speed
        while time.monotonic() < t_hold:
            held.append(srv.truth()["range_m"])
            time.sleep(0.1)
        assert standoff_m - 2.5 <= min(held) and max(held) <= standoff_m + 3.0, (min(held), max(held))
        assert shot(page, "closed_loop_at_standoff").stat().st_size > 50_000
        readme_shot(page)
        assert page.locator("#status-mode").inner_text() in ("auto", "lost")
        assert truth["range_m"] < start_range_m - 2.0
    finally:
        page.context.close()
