"""The chart panel (web/js/chart.js) in chromium: closed and not loaded by default, then the boat,
the target's estimate and their trails drawn and moving in the simulator; panning and zooming with
the mouse and the keyboard (without driving the boat); screenshots at 1280x720 and 1366x768."""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from typing import Any

import pytest

from tests.browser.pages import open_dashboard, stats, take_control_and_arm, wait_for
from tests.browser.server import OPERATOR_TOKEN, Server
from tests.browser.shots import shot

pytestmark = pytest.mark.browser
EXTRA_SHOTS = os.environ.get("USVDASH_CHART_SHOT_DIR")
"""Also copy the chart screenshots there (for a person to look at), when set."""


def chart(page: Any) -> dict[str, Any]:
    return page.evaluate("() => JSON.parse(JSON.stringify(window.__usvdash.chart))")


def marker_xy(page: Any, selector: str) -> tuple[float, float]:
    """The centre of a chart marker on screen, in CSS pixels."""
    bb = page.locator(selector).bounding_box()
    assert bb is not None, f"{selector} is not drawn"
    return bb["x"] + bb["width"] / 2, bb["y"] + bb["height"] / 2


def open_chart(page: Any) -> None:
    page.locator("#chart-summary").scroll_into_view_if_needed()
    page.click("#chart-summary")
    wait_for("the chart to load and draw", lambda: (c := chart(page))["loaded"] and c["draws"] > 0 and c["usv"], 10)
    page.locator("#chart").scroll_into_view_if_needed()


def select_true_box(srv: Server) -> None:
    """Pick the boat by the simulator's true box (through the API, before the page takes the lease)."""
    x, y, w, h = wait_for("the boat in view", lambda: srv.truth()["box"], 10)
    pad = 3
    body = {"x0": max(x - pad, 0) / 640, "y0": max(y - pad, 0) / 480,
            "x1": min(x + w + pad, 640) / 640, "y1": min(y + h + pad, 480) / 480}
    r = srv.operator.post("/api/target", json=body)
    assert r.status_code == 200, r.text
    wait_for("the tracker to lock", lambda: srv.status()["track_state"] == "tracking", 10)


def set_keep_in(page: Any, ring: list[list[float]]) -> int:
    """PUT /api/keep_in from the page's own session (the lease holder); the HTTP status."""
    return int(page.evaluate("""(ring) => fetch('/api/keep_in', {method: 'PUT', credentials: 'same-origin',
        headers: {'Content-Type': 'application/json'},
        body: JSON.stringify({area: {type: 'Polygon', coordinates: [ring]}})}).then((r) => r.status)""", ring))


def keep_shot(page: Any, name: str) -> Path:
    path = shot(page, name)
    if EXTRA_SHOTS:
        Path(EXTRA_SHOTS).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(EXTRA_SHOTS) / path.name)
    return path


def test_the_chart_is_closed_and_not_loaded_until_opened(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN, viewport=(1280, 720))
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    try:
        assert page.evaluate("document.getElementById('chart-panel').open") is False
        assert page.evaluate("typeof window.L") == "undefined"  # Leaflet is fetched on the first open
        assert not chart(page)["loaded"]
        open_chart(page)
        assert page.evaluate("typeof window.L.map") == "function"
        # the grid and the scale bar: no tiles, metres
        assert page.locator("#chart .chart-grid").count() >= 4
        scale = page.locator("#chart .leaflet-control-scale-line").inner_text()
        assert scale.endswith(" m") or scale.endswith(" km"), scale
        assert not [e for e in errors if "Content Security Policy" in e or "leaflet" in e.lower()], errors
    finally:
        page.context.close()


@pytest.mark.parametrize("viewport", [(1280, 720), (1366, 768)])
def test_the_chart_draws_the_boat_the_target_and_their_trails_moving(
    browser: Any, boat_server: Server, viewport: tuple[int, int],
) -> None:
    srv = boat_server
    page = open_dashboard(browser, srv, OPERATOR_TOKEN, viewport=viewport)
    try:
        select_true_box(srv)  # picking by hand is test_dashboard's; here only the chart matters
        take_control_and_arm(page, srv)
        open_chart(page)
        # the lease holder (this page) sets a keep-in area round the boat: the chart draws it
        x, y = (srv.truth()["usv"][k] for k in ("x_m", "y_m"))
        ring = [[x - 20, y - 25], [x + 45, y - 25], [x + 45, y + 25], [x - 20, y + 25], [x - 20, y - 25]]
        assert set_keep_in(page, ring) == 200
        wait_for("the keep-in area on the chart", lambda: page.locator("#chart .chart-keep-in").count() == 1, 5)
        first = chart(page)
        start_trail = first["trail"]
        c = wait_for("the boat to move 2 m on the chart", lambda: (c := chart(page))["usv"] and math.dist(
            c["usv"][:2], first["usv"][:2]) > 2.0 and c, 20)
        truth = srv.truth()["usv"]
        assert math.dist(c["usv"][:2], (truth["x_m"], truth["y_m"])) < 2.0  # the chart shows where it is
        assert c["trail"] > start_trail and c["target"] is not None and c["targetTrail"] >= 2
        # the target's estimate is about where the simulated target is (within a few metres)
        target = srv.truth()["target"]
        assert math.dist(c["target"], (target["x_m"], target["y_m"])) < 5.0, (c["target"], target)
        for sel in (".chart-usv", ".chart-target", ".chart-trail", ".chart-target-trail", ".chart-fov",
                    ".chart-heading", ".chart-standoff", ".chart-uncertainty"):
            assert page.locator(f"#chart {sel}").count() >= 1, sel
        along, across, _ = wait_for("the target's uncertainty", lambda: chart(page)["uncertainty"], 5)
        assert 0 < along < 10 and 0 < across < 10, (along, across)  # two sigma, metres
        # following: the boat stays in the middle of the map; not following, it moves across it
        box = page.locator("#chart").bounding_box()
        mx, my = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        x0, y0 = marker_xy(page, "#chart .chart-usv")
        assert abs(x0 - mx) < 8 and abs(y0 - my) < 8, ((x0, y0), (mx, my))
        page.click("#chart-follow")
        assert chart(page)["follow"] is False
        at = chart(page)["usv"]
        wait_for("the boat to move 1.5 m more", lambda: math.dist(chart(page)["usv"][:2], at[:2]) > 1.5, 20)
        page.wait_for_timeout(400)  # a draw (5 Hz)
        x1, y1 = marker_xy(page, "#chart .chart-usv")
        assert math.hypot(x1 - x0, y1 - y0) > 3, "the boat's marker did not move on the chart"
        page.click("#chart-follow")
        keep_shot(page, f"chart_{viewport[0]}x{viewport[1]}")
        # a small area round the boat: it holds, and the page says why (status and chart caption)
        x, y = (srv.truth()["usv"][k] for k in ("x_m", "y_m"))
        small = [[x - 3, y - 3], [x + 3, y - 3], [x + 3, y + 3], [x - 3, y + 3], [x - 3, y - 3]]
        assert set_keep_in(page, small) == 200
        page.wait_for_function("() => document.getElementById('status-reason').textContent.startsWith('keep-in: ')",
                               timeout=10_000)
        page.wait_for_function("() => document.getElementById('chart-caption').textContent.includes('keep-in: ')",
                               timeout=5_000)
        assert srv.status()["mode"] == "hold"
        keep_shot(page, f"chart_keep_in_hold_{viewport[0]}x{viewport[1]}")
    finally:
        page.context.close()


def test_pan_and_zoom_with_the_mouse_and_the_keyboard(browser: Any, settled: Server) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN, viewport=(1366, 768))
    try:
        open_chart(page)
        page.click("#chart-follow")  # off: nothing pans the map back
        box = page.locator("#chart").bounding_box()
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        before = chart(page)
        # mouse: drag 80 px right and 40 px down moves the view west and north
        page.mouse.move(cx, cy)
        page.mouse.down()
        page.mouse.move(cx + 80, cy + 40, steps=8)
        page.mouse.up()
        after = wait_for("the drag to pan", lambda: (c := chart(page))["center"] != before["center"] and c, 3)
        assert after["center"][0] < before["center"][0] and after["center"][1] > before["center"][1], (before, after)
        assert after["zoom"] == before["zoom"]
        # wheel: zooms in
        page.mouse.move(cx, cy)
        page.mouse.wheel(0, -300)
        zoomed = wait_for("the wheel to zoom", lambda: (c := chart(page))["zoom"] > after["zoom"] and c, 3)
        # keyboard, with the chart focused: arrows pan, + and - zoom, and the boat is not driven
        page.focus("#chart")
        manual_before = stats(page)["manualSent"]
        page.keyboard.press("ArrowRight")
        wait_for("ArrowRight to pan east", lambda: chart(page)["center"][0] > zoomed["center"][0], 3)
        page.wait_for_timeout(500)  # Leaflet ignores a key while its pan animation (0.25 s) runs
        panned = chart(page)
        page.keyboard.press("ArrowUp")
        wait_for("ArrowUp to pan north", lambda: chart(page)["center"][1] > panned["center"][1], 3)
        page.wait_for_timeout(500)
        page.keyboard.press("+")
        plus = wait_for("+ to zoom in", lambda: (c := chart(page))["zoom"] > zoomed["zoom"] and c, 3)
        page.wait_for_timeout(500)
        plus = chart(page)
        page.keyboard.press("-")
        wait_for("- to zoom out", lambda: chart(page)["zoom"] < plus["zoom"], 3)
        page.keyboard.press("f")
        assert chart(page)["follow"] is True
        page.wait_for_timeout(300)
        assert stats(page)["manualSent"] == manual_before, "the chart's keys drove the boat"
        keep_shot(page, "chart_pan_zoom_1366x768")
    finally:
        page.context.close()


class _TileServer:
    """A tile server on 127.0.0.1 (another origin than the page's): one small PNG for every tile."""

    def __init__(self) -> None:
        import http.server
        import threading

        import cv2
        import numpy as np

        ok, png = cv2.imencode(".png", np.full((256, 256, 3), (90, 60, 30), np.uint8))
        assert ok
        body = png.tobytes()
        served: list[str] = []
        self.served = served

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (the stdlib's name)
                served.append(self.path)
                self.send_response(200)
                self.send_header("Content-Type", "image/png")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args: Any) -> None:
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.origin = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def test_with_a_mavlink_boat_the_chart_is_in_latitude_longitude_with_its_fence_and_tiles(
    browser: Any, scene_pool: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The fake autopilot (usvdash.fakeap) with a fence: the chart's boat agrees with the last
    GLOBAL_POSITION_INT to 1 m, the fence's square and circle are drawn, and tiles come only from
    the configured origin (the CSP names it)."""
    from tests.browser.server import start_server, stop_server
    from usvdash.fakeap.client import spawn
    from usvdash.mavlink.frames import latlon_to_local_enu

    scene_pool.drop()  # one server at a time on the shared cores
    tiles = _TileServer()
    with spawn(["--fence-box", "40", "--fence-radius", "120", "--fps", "10"]) as fake:
        for key, value in {
            "PIPELINE__SOURCE": "mjpeg", "PIPELINE__SOURCE_PARAMS": f'{{"url": "{fake.mjpeg}", "hfov_deg": 60}}',
            "PIPELINE__NAV": "mavlink", "PIPELINE__NAV_PARAMS": f'{{"connection": "{fake.mavlink}"}}',
            "CONTROL__ACTUATOR": "mavlink",
            "CONTROL__ACTUATOR_PARAMS": f'{{"connection": "{fake.mavlink}", "mode": "guided"}}',
            "API__CHART_TILES": tiles.origin + "/{z}/{x}/{y}.png", "API__CHART_TILES_ATTRIBUTION": "test tiles",
        }.items():
            monkeypatch.setenv(f"USVDASH_{key}", value)
        srv = start_server(tmp_path, 1.0, ["--no-record"])
        try:
            csp = srv.operator.get("/").headers["content-security-policy"]
            assert f"img-src 'self' data: blob: {tiles.origin};" in csp, csp
            page = open_dashboard(browser, srv, OPERATOR_TOKEN, viewport=(1280, 720))
            try:
                open_chart_anywhere(page)
                c = wait_for("the chart in latitude/longitude with the boat",
                             lambda: (c := chart(page))["crs"] == "latlon" and c["usvLatLon"] and c, 20)
                assert c["tiles"] == tiles.origin + "/{z}/{x}/{y}.png"

                def gap_m() -> float:
                    sent = fake.truth()["global_position_int"]
                    drawn = chart(page)["usvLatLon"]
                    return math.hypot(*latlon_to_local_enu(*drawn, *sent))

                gaps = [gap_m() for _ in range(5)]
                assert min(gaps) < 1.0, gaps  # the chart's boat is where GLOBAL_POSITION_INT put it
                # the marker on the map is there too (Leaflet's own position of the drawn circle)
                marker = page.evaluate("""() => { const m = document.querySelector('#chart .chart-usv');
                    return m ? m.getBoundingClientRect().width : 0; }""")
                assert marker > 0
                wait_for("the autopilot's fence (square and circle)", lambda: chart(page)["fence"] >= 2, 20)
                assert page.locator("#chart .chart-fence").count() >= 2
                wait_for("tiles from the configured server",
                         lambda: page.locator("#chart img.leaflet-tile-loaded").count() >= 1, 10)
                assert tiles.served and all(p.endswith(".png") for p in tiles.served)
                assert "test tiles" in page.locator("#chart .leaflet-control-attribution").inner_text()
                scale = page.locator("#chart .leaflet-control-scale-line").inner_text()
                assert scale.endswith(" m") or scale.endswith(" km"), scale
                assert "autopilot fence" in (page.text_content("#chart-caption") or "")
                keep_shot(page, "chart_mavlink_1280x720")
            finally:
                page.context.close()
        finally:
            stop_server(srv)
            tiles.close()


def open_chart_anywhere(page: Any) -> None:
    """Open the chart without waiting for a local position (a MAVLink boat's may come later)."""
    page.locator("#chart-summary").scroll_into_view_if_needed()
    page.click("#chart-summary")
    wait_for("the chart to load", lambda: chart(page)["loaded"], 10)
    page.locator("#chart").scroll_into_view_if_needed()


@pytest.mark.parametrize("viewport", [(1280, 720), (1366, 768)])
def test_with_the_chart_open_the_arm_controls_stay_in_view(
    browser: Any, settled: Server, viewport: tuple[int, int],
) -> None:
    page = open_dashboard(browser, settled, OPERATOR_TOKEN, viewport=viewport)
    try:
        open_chart(page)
        for where in ("chart", "bottom"):
            if where == "bottom":
                page.evaluate("document.querySelector('.side-col').scrollTop = 1e6")
                page.wait_for_timeout(200)
            for button in ("#lease-btn", "#arm-btn", "#disarm-btn"):
                bb = page.locator(button).bounding_box()
                assert bb is not None and 0 <= bb["y"] and bb["y"] + bb["height"] <= viewport[1], (where, button, bb)
                # on top: the point at its centre is the button (nothing scrolled over it)
                hit = page.evaluate("([x, y]) => document.elementFromPoint(x, y).id",
                                    [bb["x"] + bb["width"] / 2, bb["y"] + bb["height"] / 2])
                assert hit == button[1:], (where, button, hit)
        page.evaluate("document.querySelector('.side-col').scrollTop = 0")
        page.locator("#chart").scroll_into_view_if_needed()
        chart_box = page.locator("#chart").bounding_box()
        arm = page.locator("#arm-btn").bounding_box()
        assert chart_box["y"] >= arm["y"] + arm["height"], "the chart scrolled under the arm controls"
        keep_shot(page, f"chart_side_column_{viewport[0]}x{viewport[1]}")
    finally:
        page.context.close()
