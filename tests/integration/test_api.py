"""The operator API against a real uvicorn on 127.0.0.1: auth, roles, video, validation, safety."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import TypeVar

import cv2
import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from usvdash.pipeline.encode import decode_video_message

from .conftest import OPERATOR, OPERATOR2, VIEWER, LiveServer

T = TypeVar("T")


class Heartbeat:
    """An operator's /ws/control link sending heartbeats at 20 Hz from a thread (bounded)."""

    def __init__(self, server: LiveServer, token: str, max_s: float = 120.0) -> None:
        self.ws = connect(server.ws_url("/ws/control"),
                          additional_headers={"Authorization": f"Bearer {token}"})
        self._stop = threading.Event()
        self._deadline = time.monotonic() + max_s
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.05) and time.monotonic() < self._deadline:
            try:
                self.ws.send(json.dumps({"type": "heartbeat"}))
            except ConnectionClosed:
                return

    def pause(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)

    def close(self) -> None:
        self.pause()
        self.ws.close()


def _wait_for(predicate: Callable[[], T], timeout_s: float, interval_s: float = 0.02) -> T:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    return predicate()


def _select_truth_target(client: httpx.Client) -> None:
    truth = _wait_for(lambda: client.get("/api/sim/truth").json()["box"], 10)
    assert truth, "the simulated target is not in view"
    x, y, w, h = truth
    W, H = 640, 480
    pad = 4
    body = {"x0": max(x - pad, 0) / W, "y0": max(y - pad, 0) / H,
            "x1": min(x + w + pad, W) / W, "y1": min(y + h + pad, H) / H}
    if (body["x1"] - body["x0"]) * (body["y1"] - body["y0"]) < 0.0011:
        cx, cy = (body["x0"] + body["x1"]) / 2, (body["y0"] + body["y1"]) / 2
        body = {"x0": cx - 0.02, "y0": cy - 0.02, "x1": cx + 0.02, "y1": cy + 0.02}
    r = client.post("/api/target", json=body)
    assert r.status_code == 200, r.text


def test_login_roles_and_status(live_server: LiveServer) -> None:
    with live_server.client() as anon:
        assert anon.get("/api/status").status_code == 401
        r = anon.post("/api/login", json={"token": "wrong"})
        assert r.status_code == 401 and "token" in r.json()["detail"]
        r = anon.post("/api/login", json={"token": VIEWER})
        assert r.status_code == 200 and r.json() == {"role": "viewer"}  # no name given: none sent
        status = anon.get("/api/status").json()  # the session cookie now authenticates
        assert status["role"] == "viewer"
        assert status["mode"] == "idle" and status["thrust"] == {"left_n": 0.0, "right_n": 0.0}
        assert anon.post("/api/arm").status_code == 403
        assert anon.post("/api/logout").status_code == 403  # cookie, but no Origin: CSRF check
        assert anon.post("/api/logout", headers={"X-Usvdash-Request": "1"}).status_code == 200
        assert anon.get("/api/status").status_code == 401


def test_health_needs_no_token(live_server: LiveServer) -> None:
    with live_server.client() as anon:
        r = anon.get("/api/health")
        assert r.status_code == 200 and r.json()["ok"] is True


def test_login_name_is_the_lease_holders_display_name(live_server: LiveServer) -> None:
    with live_server.client() as alice, live_server.client() as bob:
        for c in (alice, bob):  # cookie sessions, as the page: they pass the CSRF check this way
            c.headers["X-Usvdash-Request"] = "1"
        r = alice.post("/api/login", json={"token": OPERATOR, "name": "  Alice  "})
        assert r.status_code == 200 and r.json() == {"role": "operator", "name": "Alice"}
        assert bob.post("/api/login", json={"token": OPERATOR, "name": "Bob"}).status_code == 200
        try:
            status = alice.post("/api/lease").json()
            assert status["you_hold_lease"] and status["lease_holder_name"] == "Alice"
            seen_by_bob = bob.get("/api/status").json()
            assert seen_by_bob["lease_holder_name"] == "Alice" and not seen_by_bob["you_hold_lease"]
            r = bob.post("/api/lease")
            assert r.status_code == 409 and "'Alice'" in r.json()["detail"]
        finally:
            alice.delete("/api/lease")
        r = bob.post("/api/login", json={"token": OPERATOR, "name": "x" * 41})
        assert r.status_code == 422 and "name" in r.text


def test_selection_answers_with_the_state_it_will_be_in(live_server: LiveServer) -> None:
    with live_server.client(OPERATOR) as op:
        before = op.get("/api/status").json()
        other = "kcf" if before["tracker"] != "kcf" else "csrt"
        try:
            r = op.put("/api/selection", json={"tracker": other, "controller": "pid"})
            assert r.status_code == 200, r.text
            body = r.json()
            assert body["tracker"] == other and body["controller"] == "pid"
            assert set(body["pending"]) <= {"tracker", "controller"}
            for field in body["pending"]:  # not applied yet: what runs now is told apart
                assert body["running"][field] != body[field]
            # The controller swaps at the next control period even without a target.
            assert _wait_for(lambda: op.get("/api/status").json()["controller"] == "pid", 5)
        finally:
            op.put("/api/selection", json={"tracker": before["tracker"], "controller": before["controller"]})


def test_login_is_throttled_after_repeated_wrong_tokens(live_server: LiveServer) -> None:
    with live_server.client() as anon:
        codes = [anon.post("/api/login", json={"token": f"guess-{i}"}).status_code for i in range(12)]
        assert codes[:9] == [401] * 9 and codes[-1] == 429
        # While blocked, a right token from the same client gets 429 too: a guesser learns nothing.
        assert anon.post("/api/login", json={"token": OPERATOR}).status_code == 429
    live_server.app.state.auth.throttle._failures.clear()


def test_page_and_openapi_are_served(live_server: LiveServer) -> None:
    with live_server.client() as anon:
        assert "usvdash" in anon.get("/").text.lower()
        schema = anon.get("/openapi.json").json()
        assert "/api/arm" in schema["paths"] and "/api/sim/environment" in schema["paths"]


def test_video_frames_arrive_as_jpeg_with_metadata(live_server: LiveServer) -> None:
    with connect(live_server.ws_url("/ws/video"),
                 additional_headers={"Authorization": f"Bearer {VIEWER}"}) as ws:
        seqs = []
        for _ in range(5):
            message = ws.recv(timeout=10)
            assert isinstance(message, bytes)
            meta, jpeg = decode_video_message(message)
            seqs.append(meta["seq"])
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None and image.shape == (480, 640, 3)
    assert meta["width"] == 640 and meta["height"] == 480 and meta["t_wall_s"] > 0
    assert seqs == sorted(seqs) and len(set(seqs)) == 5
    assert meta["track_quality"] == "none" and meta["track_quality_reason"] is None  # no target picked


def test_websocket_refuses_foreign_origin_and_missing_auth(live_server: LiveServer) -> None:
    with pytest.raises(InvalidStatus):
        connect(live_server.ws_url("/ws/video"),
                additional_headers={"Authorization": f"Bearer {VIEWER}", "Origin": "http://evil.example"})
    with pytest.raises(InvalidStatus):
        connect(live_server.ws_url("/ws/telemetry"))
    with pytest.raises(InvalidStatus):  # viewers may not open the control link
        connect(live_server.ws_url("/ws/control"), additional_headers={"Authorization": f"Bearer {VIEWER}"})


def test_bad_requests_name_the_field_and_do_not_stop_the_loop(live_server: LiveServer) -> None:
    with live_server.client(OPERATOR) as op:
        t0 = op.get("/api/status").json()["t_s"]
        r = op.post("/api/target", json={"x0": 0.5, "y0": 0.5, "x1": 0.51, "y1": 0.52})
        assert r.status_code == 422 and "0.1%" in r.text
        r = op.post("/api/target", json={"x0": -1, "y0": 0.5, "x1": 0.9, "y1": 0.9})
        assert r.status_code == 422 and "x0" in r.text
        r = op.put("/api/selection", json={"tracker": "csrt2"})
        assert r.status_code == 422 and "csrt" in r.json()["detail"] and "tracker" in r.json()["detail"]
        r = op.put("/api/selection", json={"controller": "mpc"})
        assert r.status_code == 422 and "lqr" in r.json()["detail"]
        r = op.put("/api/sim/environment", json={"visibility": "smoke"})
        assert r.status_code == 422 and "visibility" in r.text
        r = op.put("/api/sim/environment", json={"bogus": 1})
        assert r.status_code == 422 and "bogus" in r.text
        r = op.post("/api/arm")
        assert r.status_code == 403  # no lease: only the holder arms
        assert r.json()["detail"]
        time.sleep(0.3)
        assert op.get("/api/status").json()["t_s"] > t0  # the loop kept running


def test_control_socket_caps_size_and_validates_messages(live_server: LiveServer) -> None:
    headers = {"Authorization": f"Bearer {OPERATOR}"}
    with connect(live_server.ws_url("/ws/control"), additional_headers=headers) as ws:
        ws.send(json.dumps({"type": "manual", "surge": 3, "yaw": 0}))
        reply = json.loads(ws.recv(timeout=5))
        assert reply["type"] == "error" and "surge" in reply["detail"]
        ws.send(json.dumps({"type": "warp"}))
        reply = json.loads(ws.recv(timeout=5))
        assert reply["type"] == "error" and "heartbeat" in reply["detail"]  # lists the valid types
        ws.send("x" * 10000)
        with pytest.raises(ConnectionClosed) as info:
            ws.recv(timeout=5)
        assert info.value.rcvd is not None and info.value.rcvd.code == 1009


def test_environment_changes_live(live_server: LiveServer) -> None:
    with live_server.client(OPERATOR) as op:
        env = op.put("/api/sim/environment", json={"visibility": "dust", "visibility_m": 200,
                                                    "wind_m_s": [1.5, -5.0]}).json()
        assert env["visibility"] == "dust" and env["visibility_m"] == pytest.approx(200)
        assert op.get("/api/sim/environment").json()["visibility"] == "dust"
        op.put("/api/sim/environment", json={"visibility": "clear", "wind_m_s": [0.0, 0.0]})


def test_sim_reset_restarts_the_scenario_disarmed(live_server: LiveServer) -> None:
    with live_server.client(OPERATOR) as op, live_server.client(VIEWER) as viewer:
        assert viewer.post("/api/sim/reset").status_code == 403
        time.sleep(0.3)
        before = op.get("/api/status").json()["t_s"]
        assert before > 0.2
        r = op.post("/api/sim/reset", json={"seed": 7})
        assert r.status_code == 200 and r.json()["t_s"] < before and r.json()["mode"] == "idle"
        assert r.json()["target_selected"] is False
        assert op.post("/api/sim/reset", json={"seed": -1}).status_code == 422
        # frames keep coming after the world's clock went back
        with connect(live_server.ws_url("/ws/video"),
                     additional_headers={"Authorization": f"Bearer {VIEWER}"}) as ws:
            message = ws.recv(timeout=10)
            assert isinstance(message, bytes)
            meta, _ = decode_video_message(message)
        assert meta["t_s"] < before + 5


def test_lease_arm_estop_and_link_loss(fast_server: LiveServer) -> None:
    server = fast_server
    with server.client(OPERATOR) as op, server.client(OPERATOR2) as op2:
        assert op.post("/api/lease").json()["you_hold_lease"] is True
        assert op2.post("/api/lease").status_code == 409  # one operator holds control
        link = Heartbeat(server, OPERATOR)
        try:
            _select_truth_target(op)
            assert _wait_for(lambda: op.get("/api/status").json()["track_state"] == "tracking", 10)
            r = op.post("/api/arm")
            assert r.status_code == 200, r.text
            assert _wait_for(lambda: op.get("/api/status").json()["mode"] == "auto", 5)
            thrust = _wait_for(lambda: any(op.get("/api/status").json()["thrust"].values()), 5)
            assert thrust, "armed but no thrust"

            # E-stop from the other operator wins at once and stays latched.
            assert op2.post("/api/estop").status_code == 200
            status = op.get("/api/status").json()
            assert status["estop"] is True and status["thrust"] == {"left_n": 0.0, "right_n": 0.0}
            assert op.post("/api/arm").status_code == 409
            assert op.post("/api/reset", json={"confirm": False}).status_code == 409
            assert op.post("/api/reset", json={"confirm": True}).status_code == 200
            assert op.get("/api/status").json()["mode"] == "idle"  # reset leaves it disarmed

            # Re-arm, then drop the link: thrust goes to zero (at the next period, on the loop's
            # clock: tests/unit/test_supervisor.py), and the status says why.
            assert op.post("/api/arm").status_code == 200, op.post("/api/arm").text
            assert _wait_for(lambda: any(op.get("/api/status").json()["thrust"].values()), 5)
            link.close()
            zero = _wait_for(lambda: not any((s := op.get("/api/status").json())["thrust"].values()) and s, 5,
                             interval_s=0.01)
            assert zero and "control link is closed" in (zero["reason"] or ""), zero
        finally:
            link.close()
            op.post("/api/disarm")
            op.delete("/api/lease")


def test_control_socket_rate_limit_closes_a_flooding_client(live_server: LiveServer) -> None:
    headers = {"Authorization": f"Bearer {OPERATOR}"}
    with connect(live_server.ws_url("/ws/control"), additional_headers=headers) as ws:
        with pytest.raises(ConnectionClosed) as info:
            for _ in range(500):  # far over api.max_messages_per_s = 100 in one burst
                ws.send(json.dumps({"type": "heartbeat"}))
            ws.recv(timeout=5)
        assert info.value.rcvd is not None and info.value.rcvd.code == 1008
    with live_server.client(OPERATOR) as op:
        assert op.get("/api/status").status_code == 200  # the server carries on


def test_3d_scene_is_proxied_behind_auth(viz_server: LiveServer) -> None:
    import viser

    with viz_server.client() as anon:
        assert anon.get("/viz/").status_code == 401
    with viz_server.client(VIEWER) as viewer:
        assert viewer.get("/api/viz").json() == {"enabled": True, "path": "/viz/"}
        page = viewer.get("/viz/")
        assert page.status_code == 200 and "<html" in page.text.lower()
    import psutil

    port = viz_server.app.state.scene.port
    listening = {c.laddr.ip for c in psutil.net_connections("tcp")
                 if c.laddr and c.laddr.port == port and c.status == psutil.CONN_LISTEN}
    assert listening == {"127.0.0.1"}  # viser (no auth of its own) listens on loopback only ...
    with pytest.raises(InvalidStatus):  # ... and its proxied socket needs a log-in
        connect(viz_server.ws_url("/viz"), subprotocols=[Subprotocol(f"viser-v{viser.__version__}")])
    with connect(viz_server.ws_url("/viz"), subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
                 additional_headers={"Authorization": f"Bearer {VIEWER}"}, max_size=None) as ws:
        assert ws.subprotocol == f"viser-v{viser.__version__}"
        assert isinstance(ws.recv(timeout=10), bytes)  # the scene's first messages arrive
