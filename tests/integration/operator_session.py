"""A scripted operator for recorded ``serve`` runs: lease, a pick, arming, teleop, a controller
switch, an e-stop and its reset, through the real REST API and ``/ws/control`` on 127.0.0.1.

Shared by the recording tests and the replay page's test, so both record the same kinds of commands.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import httpx
from websockets.sync.client import connect

HEARTBEAT_S = 0.05
ARM_TRIES = 20
"""Arming waits for the tracker's verdict 'tracking'; tried this many times, a heartbeat period apart."""


def arm(c: httpx.Client, sent: list[str], beat: Callable[[float], None]) -> None:
    """Arm (with the heartbeat going); a 409 (the tracker not yet 'tracking') is tried again, a
    bounded number of times. ``sent`` gets ``POST /api/arm``, or ``POST /api/arm refused: ...``."""
    detail = ""
    for _ in range(ARM_TRIES):
        r = c.post("/api/arm")
        if r.status_code == 200:
            sent.append("POST /api/arm")
            return
        assert r.status_code == 409, f"POST /api/arm: {r.status_code} {r.text}"
        detail = r.text
        beat(HEARTBEAT_S * 2)
    sent.append(f"POST /api/arm refused: {detail}")


def operate(base_url: str, token: str, run_s: float, *, width_px: int = 640, height_px: int = 480,
            now_s: Callable[[], float] = time.monotonic) -> list[str]:
    """Operate for ``run_s`` seconds of ``now_s`` (the wall clock, or a loop's clock); returns the
    commands sent, in order. Every REST answer must be 200 (arming may answer 409 while the tracker
    is not yet 'tracking': see ``arm``)."""
    ws_url = base_url.replace("http://", "ws://") + "/ws/control"
    headers = {"Authorization": f"Bearer {token}"}
    sent: list[str] = []
    with httpx.Client(base_url=base_url, headers=headers, timeout=10.0) as c, \
            connect(ws_url, additional_headers=headers) as ws:

        def rest(method: str, path: str, body: dict | None = None) -> None:
            r = c.request(method, path, json=body)
            assert r.status_code == 200, f"{method} {path}: {r.status_code} {r.text}"
            sent.append(f"{method} {path}")

        def beat(for_s: float, message: dict | None = None) -> None:
            end = now_s() + for_s
            while now_s() < end:  # bounded by the clock the run is measured on
                ws.send(json.dumps(message or {"type": "heartbeat"}))
                time.sleep(HEARTBEAT_S)

        t_end = now_s() + run_s
        first = c.get("/api/status").json()["controller"]
        other = "smc" if first != "smc" else "pid"
        rest("POST", "/api/lease")
        box = c.get("/api/sim/truth").json().get("box")
        if box is None:  # no boat in view: a box at the centre still records the pick
            box = [width_px * 0.45, height_px * 0.45, width_px * 0.1, height_px * 0.1]
        x, y, w, h = box
        rest("POST", "/api/target", {"x0": x / width_px, "y0": y / height_px,
                                     "x1": (x + w) / width_px, "y1": (y + h) / height_px})
        beat(run_s * 0.15)
        arm(c, sent, beat)
        beat(run_s * 0.15, {"type": "manual", "surge": 0.5, "yaw": 0.2})
        sent.append("ws manual")
        ws.send(json.dumps({"type": "manual", "surge": 0.0, "yaw": 0.0}))
        rest("PUT", "/api/selection", {"controller": other})
        beat(run_s * 0.15)
        ws.send(json.dumps({"type": "estop"}))
        sent.append("ws estop")
        rest("POST", "/api/estop")
        beat(run_s * 0.15)
        rest("POST", "/api/reset", {"confirm": True})
        rest("PUT", "/api/selection", {"controller": first})
        beat(max(0.0, t_end - now_s() - 0.2))
        rest("DELETE", "/api/lease")
    return sent
