"""The page's video over WebRTC: H.264 played, boxes drawn on the target from the data channel's
metadata, and the JPEG socket taken when WebRTC is blocked (docs/dashboard.md, "Video")."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from tests.browser.pages import FRAME_TIMEOUT_S, open_dashboard, pick_box
from tests.browser.server import (
    CHROMIUM,
    CHROMIUM_WEBRTC_ARGS,
    OPERATOR_TOKEN,
    VIEWER_TOKEN,
    WEBRTC_ENV,
    ScenePool,
    Server,
    start_server,
    stop_server,
)
from tests.waiting import wait_for

pytestmark = pytest.mark.browser
pytest.importorskip("aiortc", reason="WebRTC needs aiortc: pip install -e '.[dev]'")

BOX_COLOURS = {(0x35, 0xD6, 0xFF), (0xF0, 0xA0, 0x20)}  # tracking, doubtful (web/js/video.js)


@pytest.fixture(scope="module")
def rtc_server(scene_pool: ScenePool, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    scene_pool.drop()  # one server at a time on two cores
    srv = start_server(tmp_path_factory.mktemp("rtc"), 1.0, env_extra=WEBRTC_ENV)
    yield srv
    stop_server(srv)


@pytest.fixture(scope="module")
def rtc_browser(browser: Any) -> Iterator[Any]:
    b = browser.browser_type.launch(executable_path=str(CHROMIUM), args=CHROMIUM_WEBRTC_ARGS)
    yield b
    b.close()


def _open(b: Any, srv: Server, token: str, setup: Callable[[Any], None] | None = None) -> Any:
    """The dashboard logged in, frames showing, and the page settled on a video transport."""
    page = open_dashboard(b, srv, token, setup=setup)
    page.wait_for_function("() => window.__usvdash.videoTransport", timeout=FRAME_TIMEOUT_S * 1000)
    return page


def _iou(a: list[float], b: list[float]) -> float:
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    w = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    h = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = w * h
    return inter / (aw * ah + bw * bh - inter) if inter > 0 else 0.0


def test_page_plays_webrtc_with_the_box_drawn_on_the_target(rtc_browser: Any, rtc_server: Server) -> None:
    page = _open(rtc_browser, rtc_server, OPERATOR_TOKEN)
    try:
        s = page.evaluate("() => ({t: window.__usvdash.videoTransport, r: window.__usvdash.rtc})")
        assert s["t"] == "webrtc", page.evaluate("() => window.__usvdash.videoFallbackReason")
        assert "WebRTC" in page.inner_text("#video-transport")
        assert s["r"]["matched"] >= 5
        # The tracker on the boat: picked through the API at the boat's true box.
        rtc_server.operator.post("/api/lease").raise_for_status()
        truth = rtc_server.truth()
        assert truth["box"], "the new world's boat is not in view"
        x0, y0, x1, y1 = pick_box(truth["box"], 640, 480)
        rtc_server.operator.post("/api/target", json={"x0": x0 / 640, "y0": y0 / 480, "x1": x1 / 640,
                                                     "y1": y1 / 480}).raise_for_status()
        page.wait_for_function("() => { const s = window.__usvdash, m = s.lastMeta; return m && m.box &&"
                               " m.track_state === 'tracking' && s.rtc.matched >= 15; }", timeout=60_000)
        # One painted frame: its metadata, the canvas pixels on the box's edge, the truth then.
        shot = page.evaluate("""() => {
            const s = window.__usvdash, m = s.lastMeta, c = document.getElementById('video');
            const [x, y, w, h] = m.box, ctx = c.getContext('2d');
            const px = (u, v) => Array.from(ctx.getImageData(Math.round(u), Math.round(v), 1, 1).data
                                            .slice(0, 3));
            const edge = [];
            for (let k = 1; k < 8; k++) { edge.push(px(x + w * k / 8, y)); edge.push(px(x + w * k / 8, y + h)); }
            const inside = ctx.getImageData(Math.round(x + w / 4), Math.round(y + h / 4),
                                            Math.max(1, Math.round(w / 2)), Math.max(1, Math.round(h / 2))).data;
            let sum = 0; for (let i = 0; i < inside.length; i += 4) sum += inside[i] + inside[i + 1] + inside[i + 2];
            return {meta: m, edge, insideMean: sum / (inside.length / 4) / 3, canvas: [c.width, c.height],
                    rtc: s.rtc, transport: s.videoTransport}; }""")
        truth = rtc_server.truth()
        assert shot["transport"] == "webrtc"
        assert shot["canvas"] == [640, 480]
        near = sum(1 for p in shot["edge"] if any(sum(abs(a - b) for a, b in zip(p, c, strict=True)) < 60
                                                  for c in BOX_COLOURS))
        assert near >= 10, f"the box is not drawn where the metadata puts it: edge pixels {shot['edge']}"
        assert truth["box"] and _iou(shot["meta"]["box"], truth["box"]) > 0.3, (shot["meta"]["box"], truth["box"])
        assert shot["insideMean"] > 1.0, "the video under the box is black: no picture drawn"
        r = shot["rtc"]
        # Only the first frames go without their metadata: those painted before the data channel
        # opened, and while the RTP offset is learnt (web/js/webrtc.js).
        assert r["unmatched"] <= 0.25 * r["frames"] + 8, f"frames without their metadata: {r}"
        # getStats figures shown on the page, and the bit rate cap applied to this viewer's encoder.
        page.wait_for_function("() => window.__usvdash.rtc.bitrate_kbps !== null && window.__usvdash.rtc.width",
                               timeout=10_000)
        r = page.evaluate("() => window.__usvdash.rtc")
        assert (r["width"], r["height"]) == (640, 480)
        assert "kbit/s" in page.inner_text("#video-rtc-stats")
        page.select_option("#video-bitrate", "250000")
        wait_for("the bit rate cap applied",
                 lambda: page.evaluate("() => window.__usvdash.rtc.max_bitrate_bps") == 250000, timeout_s=5)
        peer_id = page.evaluate("() => window.__usvdash.rtcPeerId")
        r = rtc_server.operator.get(f"/api/webrtc/{peer_id}")
        assert r.status_code == 404  # another session's peer: only the page's own session sees it
    finally:
        rtc_server.operator.delete("/api/target")
        rtc_server.operator.delete("/api/lease")
        page.context.close()


@pytest.mark.parametrize("block", ["no RTCPeerConnection", "offer refused"])
def test_page_falls_back_to_the_jpeg_socket_when_webrtc_is_blocked(rtc_browser: Any, rtc_server: Server,
                                                                   block: str) -> None:
    def setup(page: Any) -> None:
        if block == "no RTCPeerConnection":
            page.add_init_script("delete window.RTCPeerConnection;")
        else:
            page.route("**/api/webrtc/offer", lambda route: route.fulfill(
                status=403, content_type="application/json", body='{"detail": "blocked by a proxy"}'))

    page = _open(rtc_browser, rtc_server, VIEWER_TOKEN, setup)
    try:
        s = page.evaluate("() => ({t: window.__usvdash.videoTransport, why: window.__usvdash.videoFallbackReason,"
                          " n: window.__usvdash.framesShown})")
        assert s["t"] == "jpeg"
        assert ("no WebRTC" if block == "no RTCPeerConnection" else "blocked by a proxy") in s["why"]
        text = page.inner_text("#video-transport")
        assert "JPEG" in text and "WebRTC" in text  # the indicator says which, and why
        page.wait_for_function(f"() => window.__usvdash.framesShown >= {s['n'] + 10}", timeout=10_000)
    finally:
        page.context.close()

