"""The page as an operator meets it (issue "First contact"): safety controls always in view, the
track-quality colours and the alarm, keyboard picking, the 3D view off until opened, and axe-core.

Each check writes a screenshot to ``out/screenshots/`` (tests/browser/shots.py) for a person to look at.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.browser.pages import (
    lock_on_target,
    open_dashboard,
    stats,
    take_control_and_arm,
    wait_for,
)
from tests.browser.server import (
    OPERATOR_TOKEN,
    VIEWER_TOKEN,
    ScenePool,
    Server,
    start_server,
    stop_server,
)
from tests.browser.shots import shot

pytestmark = pytest.mark.browser

AMBER = (0xF0, 0xA0, 0x20)


def _in_view(page: Any, selector: str) -> bool:
    """The element is inside the window and nothing covers its centre."""
    return bool(page.evaluate("""(sel) => { const el = document.querySelector(sel);
        const r = el.getBoundingClientRect();
        if (r.width === 0 || r.top < 0 || r.left < 0 || r.bottom > innerHeight || r.right > innerWidth) return false;
        const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
        return hit === el || el.contains(hit); }""", selector))


def _shown_quality_and_box_colour(page: Any) -> tuple[str, list[int] | None]:
    """The track quality of the frame on screen and, from the same drawing, the canvas pixel nearest
    to AMBER on the middle of its box's top and left edges (read in one go: both are of one frame)."""
    got = page.evaluate("""(ref) => {
        const m = window.__usvdash.lastMeta;
        if (!m || !m.box) return [m ? m.track_quality : 'none', null];
        const [x, y, w, h] = m.box;
        const g = document.getElementById('video').getContext('2d');
        let best = null, bestD = 1e9;
        for (const [px, py] of [[x + w / 2, y], [x, y + h / 2]]) {
          const d = g.getImageData(Math.max(0, Math.round(px) - 2), Math.max(0, Math.round(py) - 2), 5, 5).data;
          for (let i = 0; i < d.length; i += 4) {
            const dist = Math.abs(d[i] - ref[0]) + Math.abs(d[i + 1] - ref[1]) + Math.abs(d[i + 2] - ref[2]);
            if (dist < bestD) { bestD = dist; best = [d[i], d[i + 1], d[i + 2]]; }
          }
        }
        return [m.track_quality, best]; }""", list(AMBER))
    return str(got[0]), got[1]


def _amber(colour: list[int] | None) -> bool:
    return colour is not None and sum(abs(a - b) for a, b in zip(colour, AMBER, strict=True)) < 90


def test_estop_and_mode_stay_in_view_after_restart_scenario_at_1280x720(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN, viewport=(1280, 720))
    try:
        page.locator("#sim-reset-btn").scroll_into_view_if_needed()
        with page.expect_response("**/api/sim/reset") as resp:
            page.click("#sim-reset-btn")  # confirm() is accepted by the dialog handler
        assert resp.value.status == 200
        page.wait_for_function("() => document.getElementById('message').textContent.includes('restarted')",
                               timeout=3000)
        for sel in ("#estop-btn", "#mode-badge"):
            assert _in_view(page, sel), f"{sel} is not in view after Restart scenario"
        assert page.locator("#estop-btn").is_enabled()
        assert "Esc" in page.locator("#estop-btn").inner_text()
        assert page.locator("#mode-badge").inner_text() == "IDLE"
        shot(page, "estop_in_view_after_restart_1280x720")
        # The shortcut shown on the button works: Esc latches the e-stop from anywhere on the page.
        with page.expect_response("**/api/estop") as resp:
            page.keyboard.press("Escape")
        assert resp.value.status == 200 and settled.status()["estop"]
        page.wait_for_function("() => document.getElementById('mode-badge').textContent === 'E-STOP'", timeout=3000)
    finally:
        page.context.close()


def test_doubtful_track_turns_amber_and_armed_on_lost_track_raises_the_alarm(browser: Any, boat_server: Server) -> None:
    srv = boat_server
    page = open_dashboard(browser, srv, OPERATOR_TOKEN, viewport=(1280, 720))
    env0 = srv.operator.get("/api/sim/environment").json()
    try:
        # A keyboard pick, grown to over a quarter of the frame: an implausible box -> doubtful.
        page.focus("#video")
        page.keyboard.press("Enter")  # a box at the centre
        for _ in range(12):
            page.keyboard.press("+")
        with page.expect_response("**/api/target") as resp:
            page.keyboard.press("Enter")
        assert resp.value.status == 200, resp.value.text()
        meta = wait_for("a doubtful track", lambda: (m := stats(page)["lastMeta"])["track_quality"] == "doubtful"
                        and m["box"] and m, 10)
        assert "of the frame" in meta["track_quality_reason"], meta
        page.wait_for_function("() => document.getElementById('quality-badge').className.includes('quality-doubtful')",
                               timeout=3000)
        seen: list[Any] = []

        def amber_box() -> bool:
            seen[:] = _shown_quality_and_box_colour(page)
            return seen[0] == "doubtful" and _amber(seen[1])

        wait_for("an amber box on a doubtful frame", amber_box, 10)
        assert page.locator("#alarm").is_hidden()  # not armed: no alarm
        shot(page, "doubtful_track_amber")

        # A real lock, armed; then thick fog hides the boat: lost while armed -> the alarm.
        srv.operator.delete("/api/target")
        lock_on_target(page, srv)
        take_control_and_arm(page, srv)
        assert page.locator("#alarm").is_hidden()
        # From the page, which holds control (the world changes only for the lease holder).
        page.select_option("#visibility", "fog")
        page.locator("#visibility-m").fill("0.7")  # log10(5 m)
        page.wait_for_function("() => window.__usvdash.alarm === 'lost' || window.__usvdash.alarm === 'doubtful'",
                               timeout=30_000)
        page.wait_for_function("() => window.__usvdash.alarm === 'lost'", timeout=30_000)
        alarm = page.locator("#alarm")
        assert alarm.is_visible() and alarm.get_attribute("role") == "alert"
        assert alarm.inner_text().startswith("ALARM: armed on a lost track")
        assert page.evaluate("window.__usvdash.alarmBeeps") >= 1  # the audible part: beeps were played
        assert _in_view(page, "#alarm")
        shot(page, "armed_on_lost_track_alarm")
        # Disarming silences it (from the page: it holds control, so only it may disarm, docs/safety.md).
        refused = srv.operator.post("/api/disarm")
        assert refused.status_code == 403 and "lease" in refused.json()["detail"], refused.text
        page.click("#disarm-btn")
        page.wait_for_function("() => window.__usvdash.alarm === null", timeout=5000)
    finally:
        page.context.close()
        srv.settle()  # nobody holds control now: the weather can be put back
        srv.operator.put("/api/sim/environment", json={"visibility": env0["visibility"],
                                                        "visibility_m": env0.get("visibility_m") or 20000})


def test_3d_view_is_off_by_default_and_loads_only_when_opened(
    browser: Any, scene_pool: ScenePool, tmp_path: Path
) -> None:
    scene_pool.drop()  # one server at a time on a small machine
    srv = start_server(tmp_path, 1.0, viser=True)
    try:
        page = open_dashboard(browser, srv, OPERATOR_TOKEN, viewport=(1280, 720))
        panel = page.locator("#viz-panel")
        page.wait_for_function("() => !document.getElementById('viz-panel').hidden", timeout=5000)
        assert panel.get_attribute("open") is None and page.locator("iframe").count() == 0
        assert not page.evaluate("window.__usvdash.vizLoaded")
        shot(page, "viz_closed_by_default")
        page.locator("#viz-summary").scroll_into_view_if_needed()
        page.click("#viz-summary")
        page.wait_for_selector("#viz-frame", state="attached", timeout=5000)
        assert page.locator("#viz-frame").get_attribute("src") == "/viz/"
        page.locator("#viz-frame").scroll_into_view_if_needed()
        scene = page.frame_locator("#viz-frame")
        scene.locator("canvas[data-engine]").wait_for(state="visible", timeout=30_000)
        # viser's own panel and toasts are hidden inside the dashboard.
        scene.locator("#usvdash-hide-viser-ui").wait_for(state="attached", timeout=30_000)
        assert scene.locator(".mantine-Paper-root").evaluate_all(
            "els => els.every(e => getComputedStyle(e).display === 'none')")
        page.wait_for_timeout(1500)  # let the scene draw for the screenshot
        shot(page, "viz_opened")
        page.click("#viz-summary")  # hide it again: the scene is unloaded
        page.wait_for_selector("#viz-frame", state="detached", timeout=5000)
        assert not page.evaluate("window.__usvdash.vizLoaded")
        page.context.close()
    finally:
        stop_server(srv)


def test_keyboard_pick_moves_and_sizes_the_default_box(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN, name="Alice")
    try:
        # The name given at log-in is how the control holder is shown.
        page.click("#lease-btn")
        page.wait_for_function("() => document.getElementById('status-lease').textContent === 'Alice (you)'",
                               timeout=5000)
        page.focus("#video")
        assert page.evaluate("document.activeElement.id") == "video"
        page.keyboard.press("Enter")
        for key in ("ArrowRight", "ArrowRight", "ArrowUp", "+"):
            page.keyboard.press(key)
        with page.expect_request("**/api/target") as req:
            page.keyboard.press("Enter")
        body = req.value.post_data_json
        cx, cy = (body["x0"] + body["x1"]) / 2, (body["y0"] + body["y1"]) / 2
        assert cx == pytest.approx(0.52) and cy == pytest.approx(0.49)
        assert body["x1"] - body["x0"] == pytest.approx(0.12 * 1.15)
        assert stats(page)["manualSent"] == 0  # the arrows moved the box, they did not drive
        # The focus ring is drawn on the focused video (not removed by the style sheet).
        outline = page.evaluate("getComputedStyle(document.getElementById('video')).outlineStyle")
        assert outline != "none"
        shot(page, "keyboard_pick_and_holder_name")
    finally:
        settled.operator.delete("/api/target")
        page.context.close()


def _serious(page: Any) -> list[dict[str, Any]]:
    from axe_playwright_python.sync_playwright import Axe  # type: ignore[import-untyped]

    results = Axe().run(page)
    violations = results.response["violations"]
    found = ", ".join(f"{v['id']}={v['impact']}" for v in violations) or "none"
    engine = results.response.get("testEngine", {}).get("version")
    print(f"axe-core {engine}: {len(violations)} violations ({found}), "
          f"{len(results.response['passes'])} rules passed")
    return [v for v in violations if v.get("impact") in ("serious", "critical")]


def _describe(violations: list[dict[str, Any]]) -> str:
    return "; ".join(f"{v['id']} ({v['impact']}): {[n['target'] for n in v['nodes']][:3]}" for v in violations)


def test_axe_core_finds_no_serious_or_critical_violations(browser: Any, settled: Server) -> None:
    pytest.importorskip("axe_playwright_python", reason="dev extra axe-playwright-python (axe-core)")
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    login = context.new_page()
    try:
        login.goto(settled.base_url + "/")
        login.wait_for_selector("#login-form", state="visible")
        bad = _serious(login)
        assert not bad, f"log-in page: {_describe(bad)}"
        shot(login, "axe_login_page")
    finally:
        context.close()
    for token, name in ((OPERATOR_TOKEN, "operator"), (VIEWER_TOKEN, "viewer")):
        page = open_dashboard(browser, settled, token, viewport=(1280, 720))
        try:
            bad = _serious(page)
            assert not bad, f"dashboard as {name}: {_describe(bad)}"
            shot(page, f"axe_dashboard_{name}")
        finally:
            page.context.close()


EMERGENCY_CONTROLS = ("#lease-btn", "#arm-btn", "#disarm-btn", "#estop-btn")
SMALL_SCREENS = ((1280, 720), (1366, 768))


def _check_emergency_controls(browser: Any, srv: Server, radar: bool) -> None:
    """At both small sizes, freshly opened (never scrolled): the four controls inside the window, uncovered."""
    for width, height in SMALL_SCREENS:
        page = open_dashboard(browser, srv, OPERATOR_TOKEN, viewport=(width, height))
        try:
            if radar:
                page.wait_for_selector("#radar-panel", state="visible", timeout=10_000)
            else:  # two seconds of telemetry without a scan: the panel stays away
                page.wait_for_function("() => window.__usvdash.telemetryCount >= 20", timeout=10_000)
                assert page.locator("#radar-panel").is_hidden()
            assert page.evaluate("[scrollX, scrollY, document.querySelector('.side-col').scrollTop]") == [0, 0, 0]
            for selector in EMERGENCY_CONTROLS:
                box = page.locator(selector).bounding_box()
                assert box is not None, selector
                assert 0 <= box["x"] and box["x"] + box["width"] <= width, (selector, box, width)
                assert 0 <= box["y"] and box["y"] + box["height"] <= height, (selector, box, height)
                assert _in_view(page, selector), f"{selector} covered at {width}x{height}"
            shot(page, f"emergency_controls_{width}x{height}_radar_{'on' if radar else 'off'}")
        finally:
            page.context.close()


def test_emergency_controls_in_view_at_small_sizes_with_the_radar(browser: Any, settled: Server) -> None:
    """Take control, Arm, Disarm and E-STOP need no scrolling at 1280x720 and 1366x768 (the simulator's LiDAR on)."""
    _check_emergency_controls(browser, settled, radar=True)


def test_emergency_controls_in_view_at_small_sizes_without_the_radar(
    browser: Any, scene_pool: ScenePool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same with avoidance off (no scan in the telemetry: no Surroundings panel)."""
    scene_pool.drop()  # one server at a time on a small machine
    monkeypatch.setenv("USVDASH_PIPELINE__AVOIDANCE__ENABLED", "false")
    srv = start_server(tmp_path, 1.0)
    try:
        _check_emergency_controls(browser, srv, radar=False)
    finally:
        stop_server(srv)


def _pick_beside_the_boat(page: Any, srv: Server) -> dict[str, Any]:
    """A box ~30 px beside the boat (towards the wider stretch of water); the first doubtful frame."""
    meta = stats(page)["lastMeta"]
    truth = srv.truth()["box"]
    assert truth, "the boat must be in view"
    x, y, w, h = truth
    side = 1 if x + w / 2 < meta["width"] / 2 else -1
    grow = max(0.0, (0.0015 * meta["width"] * meta["height"]) ** 0.5 - min(w, h))
    w, h = w + grow, h + grow
    x0 = x + w + 30 if side > 0 else x - 30 - 2 * w
    box = {"x0": x0 / meta["width"], "y0": y / meta["height"],
           "x1": (x0 + w) / meta["width"], "y1": (y + h) / meta["height"]}
    assert 0 <= box["x0"] < box["x1"] <= 1, box
    assert srv.operator.post("/api/target", json=box).status_code == 200
    seen: dict[str, Any] = wait_for("a doubtful frame on the water", lambda: (m := stats(page)["lastMeta"])["box"]
                                    and m["track_quality"] == "doubtful" and m, 10)
    return seen


def _arm_enabled_within(page: Any, seconds: float) -> bool:
    try:
        page.wait_for_function("() => !document.getElementById('arm-btn').disabled", timeout=seconds * 1000)
    except Exception:  # Playwright's TimeoutError: the track is not armable now
        return False
    return True


def test_a_pick_beside_the_boat_is_doubtful_and_label_and_alarm_show_one_number(
    browser: Any, boat_server: Server
) -> None:
    """The issue's drag that landed ~30 px beside the moving boat: never "tracking 1.00" on empty sea,
    and the box's label, the badge and (armed) the alarm carry the same frame's score."""
    srv = boat_server
    page = open_dashboard(browser, srv, OPERATOR_TOKEN, viewport=(1366, 768))
    try:
        # A box on the water may be declared lost before the page has taken control, or just after
        # arming (the alarm then says "lost", with no score): a lost track cannot be armed, so control
        # is given back and the pick made again beside where the boat is now, at most three times.
        alarm_js = """() => {
            const s = window.__usvdash, a = document.getElementById('alarm');
            return s.alarm && !a.hidden && s.track && s.track.score !== null
              ? { label: s.boxLabel, alarm: a.textContent, score: s.track.scoreText, meta: s.lastMeta.score }
              : null; }"""
        got = None
        for _ in range(3):
            seen = _pick_beside_the_boat(page, srv)
            assert seen["score"] is not None and seen["score"] < 0.35, seen
            assert "low confidence" in seen["track_quality_reason"], seen
            page.click("#lease-btn")
            wait_for("the lease", lambda: page.evaluate("window.__usvdash.status.you_hold_lease"), 5)
            if _arm_enabled_within(page, 2.0):
                shot(page, "pick_on_water_doubtful")
                # Label, badge and alarm read one frame's view: armed, all three carry its score.
                try:
                    with page.expect_response("**/api/arm", timeout=5000) as resp:
                        page.click("#arm-btn", timeout=5000)
                    armed_ok = resp.value.status == 200
                except Exception:  # Playwright's TimeoutError: lost meanwhile, the button went disabled
                    armed_ok = False
                if armed_ok:
                    try:
                        wait_for("armed", lambda: srv.status()["armed"], 5)
                        got = wait_for("the alarm on the water pick", lambda: page.evaluate(alarm_js), 10)
                        break
                    except AssertionError:  # lost before the alarm showed a score: again
                        pass
            page.click("#lease-btn")  # give control back (and disarm): the next pick comes from another client
            wait_for("the lease given back", lambda: not page.evaluate("window.__usvdash.status.you_hold_lease"), 5)
        assert got is not None, "the pick beside the boat was lost before its alarm showed a score, three times"
        assert got["score"] == f"{got['meta']:.2f}"
        assert got["score"] in got["label"] and f"score {got['score']}" in got["alarm"], got
        assert not got["label"].startswith("tracking"), got
        shot(page, "pick_on_water_armed_alarm")
    finally:
        srv.operator.post("/api/disarm")
        srv.operator.delete("/api/target")
        page.context.close()
