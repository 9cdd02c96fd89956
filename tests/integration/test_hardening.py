"""Issue 11: each defect found by attacking the landed server, now answered right (real uvicorn).

Every test ends by checking the live loop still runs (its simulated time moves on).
"""

from __future__ import annotations

import json
import socket
import time
import types
from collections.abc import Iterator

import httpx
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import ClientConnection, connect

from .conftest import OPERATOR, OPERATOR2, VIEWER, LiveServer

BIG = 50 * 2**20
CUSTOM = {"X-Usvdash-Request": "1"}


def _loop_keeps_running(server: LiveServer) -> None:
    t0 = server.loop.status()["t_s"]
    deadline = time.monotonic() + 5
    while server.loop.status()["t_s"] <= t0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.loop.status()["t_s"] > t0, "the live loop stopped"


def _raw_request(port: int, head: str, body: bytes = b"", read_s: float = 5.0) -> tuple[int, bytes]:
    """Send ``head`` (+ part of a body) on a raw socket; the status code and everything read back."""
    with socket.create_connection(("127.0.0.1", port), timeout=read_s) as s:
        s.sendall(head.encode() + b"\r\n" + body)
        data = b""
        with_deadline = time.monotonic() + read_s
        while time.monotonic() < with_deadline:
            try:
                chunk = s.recv(65536)
            except (TimeoutError, ConnectionResetError):
                break
            if not chunk:
                break
            data += chunk
            if b"\r\n\r\n" in data and len(data) > 2**20:
                break
    return int(data.split(b" ", 2)[1]), data


@pytest.fixture(autouse=True)
def _fresh_throttle(live_server: LiveServer) -> Iterator[None]:
    live_server.app.state.auth.throttle._failures.clear()
    yield
    live_server.app.state.auth.throttle._failures.clear()


# ---------------------------------------------------------------- unbounded bodies, echoed back
@pytest.mark.parametrize("path", ["/api/login", "/api/target"])
def test_a_declared_50_mb_body_is_refused_with_413_before_it_is_read(live_server: LiveServer, path: str) -> None:
    head = (f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1:{live_server.port}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {BIG}\r\n")
    code, reply = _raw_request(live_server.port, head, b'{"token": "' + b"a" * 60000)
    assert code == 413 and len(reply) < 2000  # not read, not echoed; /api/target: 413 before 401
    assert b"api.max_body_bytes" in reply
    _loop_keeps_running(live_server)


def test_a_chunked_body_is_cut_off_at_the_limit(live_server: LiveServer) -> None:
    def chunks() -> Iterator[bytes]:
        for _ in range(BIG // 65536):  # stops early: the server answers after 16 KiB
            yield b"a" * 65536

    with live_server.client() as anon:
        try:
            r = anon.post("/api/login", content=chunks(), headers={"Content-Type": "application/json"})
        except httpx.HTTPError:  # the server may close while we still write: also a refusal
            r = None
    assert r is None or (r.status_code == 413 and len(r.content) < 2000)
    _loop_keeps_running(live_server)


def test_four_parallel_50_mb_log_ins_do_not_grow_the_server(live_server: LiveServer) -> None:
    import threading

    import psutil

    head = (f"POST /api/login HTTP/1.1\r\nHost: 127.0.0.1:{live_server.port}\r\n"
            f"Content-Type: application/json\r\nTransfer-Encoding: chunked\r\n")
    chunk = b"%x\r\n%s\r\n" % (65536, b"a" * 65536)
    codes: list[int] = []

    def upload() -> None:
        with socket.create_connection(("127.0.0.1", live_server.port), timeout=10) as s:
            s.sendall(head.encode() + b"\r\n")
            try:
                for _ in range(BIG // 65536):  # the server answers and stops reading long before
                    s.sendall(chunk)
            except OSError:
                pass
            try:
                codes.append(int(s.recv(4096).split(b" ", 2)[1]))
            except (OSError, IndexError, ValueError):
                codes.append(0)

    rss0 = psutil.Process().memory_info().rss
    threads = [threading.Thread(target=upload) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    grown_mb = (psutil.Process().memory_info().rss - rss0) / 2**20
    assert codes == [413] * 4 and grown_mb < 30, (codes, grown_mb)  # was +476 MB for four
    _loop_keeps_running(live_server)


def test_a_422_never_echoes_the_input(live_server: LiveServer) -> None:
    junk = "x" * 15000
    with live_server.client() as anon:
        r = anon.post("/api/login", json={"token": junk})
    assert r.status_code == 422 and junk[:300] not in r.text and "token" in r.json()["detail"]


# ---------------------------------------------------------------- 500s
@pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_non_finite_numbers_get_422_naming_the_field(live_server: LiveServer, number: str) -> None:
    with live_server.client(OPERATOR) as op:
        r = op.post("/api/target", content=f'{{"x0": {number}, "y0": 0.1, "x1": 0.5, "y1": 0.5}}',
                    headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and "x0" in r.json()["detail"] and "finite" in r.json()["detail"]
        r = op.put("/api/sim/environment", content=f'{{"wind_m_s": [{number}, 0], "severity": {number}}}',
                   headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and "wind_m_s" in r.json()["detail"]
    _loop_keeps_running(live_server)


def test_viz_proxy_answers_400_on_bad_paths_and_502_on_a_dead_upstream(live_server: LiveServer) -> None:
    with socket.socket() as s:  # a port where nothing listens
        s.bind(("127.0.0.1", 0))
        dead_port = s.getsockname()[1]
    app = live_server.app
    saved, app.state.scene = app.state.scene, types.SimpleNamespace(port=dead_port)
    try:
        with live_server.client(VIEWER) as viewer:
            for bad in ("%09", "..%2f..%2fetc/passwd", "a/%2e%2e/b", "%00", "a%20b"):
                r = viewer.get(f"/viz/{bad}")
                assert r.status_code == 400 and "path" in r.json()["detail"], (bad, r.status_code)
            # a line break does not even match the route (Starlette's path pattern stops there)
            assert viewer.get("/viz/x%0d%0aHost:%20evil").status_code == 404
            r = viewer.get("/viz/index.html")
            assert r.status_code == 502 and "did not answer" in r.json()["detail"]
    finally:
        app.state.scene = saved
    _loop_keeps_running(live_server)


def test_a_binary_frame_on_the_control_socket_closes_it_with_1003(live_server: LiveServer) -> None:
    with connect(live_server.ws_url("/ws/control"),
                 additional_headers={"Authorization": f"Bearer {OPERATOR}"}) as ws:
        ws.send(b"\x00\x01binary")
        with pytest.raises(ConnectionClosed) as info:
            ws.recv(timeout=5)
    assert info.value.rcvd is not None and info.value.rcvd.code == 1003
    _loop_keeps_running(live_server)


# ---------------------------------------------------------------- the throttle
def test_a_new_x_forwarded_for_per_guess_does_not_get_round_the_throttle(live_server: LiveServer) -> None:
    with live_server.client() as anon:
        codes = [anon.post("/api/login", json={"token": f"guess-{i}"},
                           headers={"X-Forwarded-For": f"10.9.{i}.1"}).status_code for i in range(12)]
    assert codes[:10] == [401] * 10 and codes[10:] == [429, 429]


def test_bearer_and_socket_token_guesses_are_throttled_too(live_server: LiveServer) -> None:
    codes = []
    for i in range(6):
        with live_server.client(f"bearer-guess-{i}") as guess:
            codes.append(guess.get("/api/status").status_code)
    for i in range(4):
        with pytest.raises(InvalidStatus):
            connect(live_server.ws_url(f"/ws/video?token=socket-guess-{i}"))
    assert codes == [401] * 6
    with live_server.client("one-more-guess") as guess:
        r = guess.get("/api/status")
    assert r.status_code == 429 and int(r.headers["Retry-After"]) >= 1
    with live_server.client(VIEWER) as right:  # right token, same address: blocked as well
        assert right.get("/api/status").status_code == 429
    with pytest.raises(InvalidStatus) as info:
        connect(live_server.ws_url(f"/ws/video?token={VIEWER}"))
    assert info.value.response.status_code == 403


def test_someone_elses_guesses_do_not_lock_out_a_browser_that_logged_in_before(live_server: LiveServer) -> None:
    with live_server.client() as browser:
        assert browser.post("/api/login", json={"token": OPERATOR}).status_code == 200
        assert browser.post("/api/logout", headers=CUSTOM).status_code == 200
        with live_server.client() as attacker:  # same address (127.0.0.1), no device cookie
            codes = [attacker.post("/api/login", json={"token": f"g{i}"}).status_code for i in range(12)]
            assert codes[-1] == 429
            assert attacker.post("/api/login", json={"token": OPERATOR}).status_code == 429
        r = browser.post("/api/login", json={"token": OPERATOR})
        assert r.status_code == 200 and r.json() == {"role": "operator"}


# ---------------------------------------------------------------- CSRF, Host, headers
@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:1", "https://127.0.0.1:{port}",
                                    "null"])
def test_state_changes_with_the_cookie_and_a_foreign_origin_get_403(live_server: LiveServer, origin: str) -> None:
    origin = origin.format(port=live_server.port)
    with live_server.client() as browser:
        assert browser.post("/api/login", json={"token": OPERATOR2}).status_code == 200
        for method, path in (("POST", "/api/estop"), ("POST", "/api/lease"), ("POST", "/api/sim/reset"),
                             ("PUT", "/api/sim/environment"), ("POST", "/api/logout")):
            r = browser.request(method, path, headers={"Origin": origin}, json={})
            assert r.status_code == 403 and "Origin" in r.json()["detail"], (method, path, r.text)
        assert not live_server.loop.status()["estop"]
        own = {"Origin": f"http://127.0.0.1:{live_server.port}"}
        assert browser.get("/api/status").json()["lease_holder"] is None
        r = browser.post("/api/lease", headers=own)
        assert r.status_code == 200 and r.json()["you_hold_lease"]
        assert browser.delete("/api/lease", headers=own).status_code == 200
        assert browser.post("/api/logout", headers=own).status_code == 200
    _loop_keeps_running(live_server)


def test_a_foreign_host_is_refused_on_http_and_on_sockets(live_server: LiveServer) -> None:
    with live_server.client(VIEWER) as viewer:
        r = viewer.get("/api/status", headers={"Host": "evil.example"})
        assert r.status_code == 400 and "api.allowed_hosts" in r.json()["detail"]
        assert viewer.get("/api/status", headers={"Host": f"localhost:{live_server.port}"}).status_code == 200
    rebinding = {"Authorization": f"Bearer {VIEWER}", "Host": f"evil.example:{live_server.port}",
                 "Origin": f"http://evil.example:{live_server.port}"}
    with pytest.raises(InvalidStatus):  # DNS-rebinding shape: Host and Origin both foreign
        connect(live_server.ws_url("/ws/telemetry"), additional_headers=rebinding)
    with pytest.raises(InvalidStatus):  # the Origin's scheme counts too
        connect(live_server.ws_url("/ws/telemetry"),
                additional_headers={"Authorization": f"Bearer {VIEWER}",
                                    "Origin": f"https://127.0.0.1:{live_server.port}"})
    with connect(live_server.ws_url("/ws/telemetry"),
                 additional_headers={"Authorization": f"Bearer {VIEWER}",
                                     "Origin": f"http://127.0.0.1:{live_server.port}"}) as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "telemetry"


def test_security_headers_and_no_cdn_docs(live_server: LiveServer) -> None:
    with live_server.client() as anon:
        for path in ("/", "/api/status", "/openapi.json"):
            r = anon.get(path)
            csp = r.headers["content-security-policy"]
            assert "default-src 'self'" in csp and "frame-ancestors 'none'" in csp, path
            assert r.headers["x-content-type-options"] == "nosniff"
            assert r.headers["referrer-policy"] == "no-referrer"
            assert r.headers["x-frame-options"] == "DENY"
        assert anon.get("/docs").status_code == 404 and anon.get("/redoc").status_code == 404
        page = anon.get("/").text
    assert "<script>" not in page and " style=" not in page  # nothing inline for the CSP to block


# ---------------------------------------------------------------- loose coercion
@pytest.mark.parametrize("confirm", ['"yes"', "1", '"true"'])
def test_a_non_bool_confirm_does_not_clear_the_estop(live_server: LiveServer, confirm: str) -> None:
    with live_server.client(OPERATOR) as op:
        assert op.post("/api/estop").status_code == 200
        r = op.post("/api/reset", content=f'{{"confirm": {confirm}}}',
                    headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and "confirm" in r.json()["detail"]
        assert op.get("/api/status").json()["estop"] is True
        r = op.post("/api/target", json={"x0": "0.1", "y0": 0.1, "x1": 0.5, "y1": 0.5})
        assert r.status_code == 422 and "x0" in r.json()["detail"]
        r = op.post("/api/lease", json={"take_over": "yes"})
        assert r.status_code == 422 and "take_over" in r.json()["detail"]
        assert op.post("/api/reset", json={"confirm": True}).status_code == 200
        assert op.get("/api/status").json()["estop"] is False
    _loop_keeps_running(live_server)


# ---------------------------------------------------------------- sessions
def _open_sockets(server: LiveServer, cookie: str, operator: bool) -> list[ClientConnection]:
    headers = {"Cookie": f"usvdash_session={cookie}"}
    paths = ["/ws/telemetry", "/ws/video"] + (["/ws/control"] if operator else [])
    return [connect(server.ws_url(p), additional_headers=headers) for p in paths]


def _closed_code(ws: ClientConnection, timeout_s: float = 5.0) -> int | None:
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            ws.recv(timeout=max(deadline - time.monotonic(), 0.01))
    except ConnectionClosed as exc:
        return exc.rcvd.code if exc.rcvd else None
    except TimeoutError:
        return None
    return None


def test_logout_closes_the_sessions_sockets_and_releases_its_lease(live_server: LiveServer) -> None:
    with live_server.client() as browser:
        assert browser.post("/api/login", json={"token": OPERATOR}).status_code == 200
        cookie = browser.cookies["usvdash_session"]
        sockets = _open_sockets(live_server, cookie, operator=True)
        assert browser.post("/api/lease", headers=CUSTOM).json()["you_hold_lease"]
        assert live_server.loop.status()["lease_holder"] is not None
        assert browser.post("/api/logout", headers=CUSTOM).status_code == 200
        assert [_closed_code(ws) for ws in sockets] == [4401, 4401, 4401]
        assert live_server.loop.status()["lease_holder"] is None
        assert browser.get("/api/status", cookies={"usvdash_session": cookie}).status_code == 401
    _loop_keeps_running(live_server)


def test_an_idle_session_expires_and_its_sockets_close(live_server: LiveServer) -> None:
    sessions = live_server.app.state.auth.sessions
    saved = sessions.idle_s
    with live_server.client() as browser:
        assert browser.post("/api/login", json={"token": VIEWER}).status_code == 200
        cookie = browser.cookies["usvdash_session"]
        (telemetry, video) = _open_sockets(live_server, cookie, operator=False)
        sessions.idle_s = 0.3
        try:
            assert _closed_code(telemetry, 6) == 4401 and _closed_code(video, 2) == 4401
        finally:
            sessions.idle_s = saved
        assert browser.get("/api/status").status_code == 401
