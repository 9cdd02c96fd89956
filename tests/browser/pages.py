"""What a person does on the page, as functions the browser tests share (log in, drag, arm, ...)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tests.browser.server import Server
from tests.waiting import wait_for

FRAME_TIMEOUT_S = 20.0
MIN_PICK_AREA_FRAC = 0.0012  # a little over the page's 0.1 %: smaller drags are ignored


def open_dashboard(browser: Any, server: Server, token: str, *, viewport: tuple[int, int] = (1440, 900),
                   name: str | None = None, setup: Callable[[Any], None] | None = None) -> Any:
    """A fresh browser context (own cookie jar) logged in with ``token`` (and the display ``name``);
    frames already showing. ``setup(page)`` runs before the page loads (init scripts, routes)."""
    context = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
    page = context.new_page()
    page.on("dialog", lambda d: d.accept())  # confirm() for take-over and reset
    if setup is not None:
        setup(page)
    page.goto(server.base_url + "/")
    page.fill("#token-input", token)
    if name is not None:
        page.fill("#name-input", name)
    page.click("#login-btn")
    page.wait_for_selector("#dashboard", state="visible", timeout=10_000)
    page.wait_for_function("() => window.__usvdash && window.__usvdash.framesShown >= 5",
                           timeout=FRAME_TIMEOUT_S * 1000)
    return page


def stats(page: Any) -> dict[str, Any]:
    return page.evaluate("""() => { const s = window.__usvdash;
        return {framesShown: s.framesShown, lastSeq: s.lastSeq, lastMeta: s.lastMeta, status: s.status,
                plotUpdates: s.plotUpdates, telemetryCount: s.telemetryCount, role: s.role,
                heartbeatsSent: s.heartbeatsSent, manualSent: s.manualSent, stopsSent: s.stopsSent,
                manualAtLastStop: s.manualAtLastStop,
                latencies_ms: s.latencies_ms.slice(-200)}; }""")


def pick_box(truth_box: list[float], width_px: int, height_px: int) -> tuple[float, float, float, float]:
    """The ground-truth box, grown about its centre to at least ``MIN_PICK_AREA_FRAC`` of the frame."""
    x, y, w, h = truth_box
    need = MIN_PICK_AREA_FRAC * width_px * height_px
    if w * h < need:
        k = (need / max(w * h, 1.0)) ** 0.5
        cx, cy = x + w / 2, y + h / 2
        w, h = w * k, h * k
        x, y = cx - w / 2, cy - h / 2
    x0, y0 = max(0.0, x), max(0.0, y)
    return x0, y0, min(float(width_px), x + w), min(float(height_px), y + h)


def drag_on_video(page: Any, box_px: tuple[float, float, float, float], width_px: int, height_px: int) -> None:
    """Press, move and release the mouse over the canvas from one corner of ``box_px`` to the other."""
    bb = page.locator("#video").bounding_box()
    sx, sy = bb["width"] / width_px, bb["height"] / height_px
    x0, y0, x1, y1 = box_px
    page.mouse.move(bb["x"] + x0 * sx, bb["y"] + y0 * sy)
    page.mouse.down()
    page.mouse.move(bb["x"] + x1 * sx, bb["y"] + y1 * sy, steps=6)
    page.mouse.up()


def on_target(track_box: list[float] | None, truth_box: list[float] | None) -> bool:
    """The tracker's box holds the boat: IoU >= 0.3 or >= 60 % of the true box inside it, centres close.

    Not IoU: a pick box is grown to >= 0.1 % of the frame, larger than the boat at 30 m, and the
    trackers keep that size, so a correct lock can have a low IoU.
    """
    if not track_box or not truth_box:
        return False
    tx, ty, tw, th = track_box
    gx, gy, gw, gh = truth_box
    ix = max(0.0, min(tx + tw, gx + gw) - max(tx, gx))
    iy = max(0.0, min(ty + th, gy + gh) - max(ty, gy))
    inter = ix * iy
    inside = inter / max(gw * gh, 1e-9)
    iou = inter / max(tw * th + gw * gh - inter, 1e-9)
    dx, dy = (tx + tw / 2) - (gx + gw / 2), (ty + th / 2) - (gy + gh / 2)
    centred = (dx * dx + dy * dy) ** 0.5 <= 0.3 * max(tw, th, gw, gh)
    return (iou >= 0.3 or inside >= 0.6) and centred


def lock_on_target(page: Any, server: Server) -> dict[str, Any]:
    """Drag a box on the boat (from the simulator's truth) and wait until the tracker follows it."""
    meta = stats(page)["lastMeta"]
    w_px, h_px = meta["width"], meta["height"]
    truth = wait_for("the boat in view", lambda: (t := server.truth())["box"] and t, 10)
    with page.expect_response("**/api/target") as resp:
        drag_on_video(page, pick_box(truth["box"], w_px, h_px), w_px, h_px)
    assert resp.value.status == 200, resp.value.text()

    last: list[Any] = []

    def locked() -> dict[str, Any] | None:
        m, t = stats(page)["lastMeta"], server.truth()
        last[:] = [m["track_state"], m["box"], t["box"]]
        # Held for three looks in a row, not one lucky frame.
        ok = m["track_state"] == "tracking" and m["seq"] > first_seq and on_target(m["box"], t["box"])
        hits.append(ok)
        return m if hits[-3:] == [True] * 3 else None

    hits: list[bool] = []
    first_seq = meta["seq"]
    try:
        return wait_for("the tracker to lock on the boat", locked, 10, every_s=0.1)
    except AssertionError as exc:
        raise AssertionError(f"{exc}; state, tracker box, true box: {last}") from None


def take_control_and_arm(page: Any, server: Server) -> dict[str, Any]:
    """Click "Take control" (taking over if needed) then Arm; returns the armed status."""
    page.click("#lease-btn")
    wait_for("the lease", lambda: page.evaluate("window.__usvdash.status.you_hold_lease"), 5)
    with page.expect_response("**/api/arm") as resp:
        page.click("#arm-btn")
    assert resp.value.status == 200, resp.value.text()
    return wait_for("armed", lambda: (s := server.status())["armed"] and s, 5)


def thrust_n(status: dict[str, Any]) -> float:
    th = status["thrust"]
    return abs(th["left_n"]) + abs(th["right_n"])
