"""Issue 27, the web side: device ids, rate limits, socket caps, names, headers, sockets (real uvicorn).

Each server here is the app on 127.0.0.1 (port 0) with the settings the test is about; every
client is on 127.0.0.1, so "per client address" means all of them together.
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterator

import httpx
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect
from websockets.sync.connection import Connection

from usvdash.api import auth as auth_module

from .conftest import OPERATOR, OPERATOR2, VIEWER, LiveServer, _serve

CUSTOM = {"X-Usvdash-Request": "1"}
HIGH = {"per_s": 100000.0, "burst": 100000.0}
"""A limit no test reaches, for servers whose test is about something else."""


def _closed(ws: Connection, timeout_s: float = 5.0) -> tuple[int | None, str]:
    """The close code and reason the server sent (None: still open after ``timeout_s``)."""
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            ws.recv(timeout=max(deadline - time.monotonic(), 0.01))
    except ConnectionClosed as exc:
        return (exc.rcvd.code, exc.rcvd.reason) if exc.rcvd else (None, "")
    except TimeoutError:
        pass
    return None, ""


def _bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


_clients: dict[str, httpx.Client] = {}


def _login(server: LiveServer, token: str, name: str | None = None,
           cookies: dict[str, str] | None = None) -> httpx.Response:
    """A log-in with only ``cookies`` (one kept-alive client per server: no cookie jar carried over)."""
    client = _clients.get(server.base_url)
    if client is None:
        client = _clients[server.base_url] = httpx.Client(base_url=server.base_url, timeout=10.0)
    client.cookies.clear()
    for key, value in (cookies or {}).items():
        client.cookies.set(key, value)
    return client.post("/api/login", json={"token": token} if name is None else {"token": token, "name": name})


@pytest.fixture(scope="module")
def login_server() -> Iterator[LiveServer]:
    """Log-in floods are allowed through the rate limit here: the device-id rules are under test."""
    yield from _serve(sim_speed=1.0, **{"api.limits.login": HIGH, "api.limits.login_total": HIGH,
                                        "api.limits.open_route": HIGH, "api.limits.open_route_total": HIGH})


@pytest.fixture(scope="module")
def limits_server() -> Iterator[LiveServer]:
    """Small limits, so that reaching them takes a few requests, not thousands."""
    yield from _serve(sim_speed=1.0, **{
        "api.limits.open_route": {"per_s": 5.0, "burst": 10.0},
        "api.limits.open_route_total": {"per_s": 1000.0, "burst": 1000.0},
        "api.limits.socket_message": {"per_s": 20.0, "burst": 40.0},
        "api.limits.max_sockets_per_client": 3, "api.limits.max_sockets_total": 5,
        "api.max_messages_per_s": 1000.0,
    })


@pytest.fixture(autouse=True)
def _fresh_credentials(request: pytest.FixtureRequest) -> Iterator[None]:
    """Each test starts with no wrong tokens counted and a full device-id budget."""
    server = request.getfixturevalue("login_server") if "login_server" in request.fixturenames else None
    if server is not None:
        server.app.state.auth.throttle._failures.clear()
        server.app.state.auth._mints.clear()
    yield
    if server is not None:
        server.app.state.auth.throttle._failures.clear()


# ---------------------------------------------------------------- item 4: device ids
def test_device_ids_cannot_be_minted_for_free(login_server: LiveServer) -> None:
    """20 cookie-less viewer log-ins used to give 20 device ids, each with 10 guesses (200)."""
    server = login_server
    devices = {d for d in (_login(server, VIEWER).cookies.get("usvdash_device") for _ in range(20)) if d}
    limits = server.app.state.settings.api.limits
    assert 1 <= len(devices) <= limits.new_devices_per_address, len(devices)
    for i in range(12):  # lock the address itself
        _login(server, f"address-guess-{i}")
    assert _login(server, VIEWER).status_code == 429
    guesses = 0
    for device in devices:
        for i in range(20):
            r = _login(server, f"device-guess-{i}", cookies={"usvdash_device": device})
            if r.status_code != 401:
                break
            guesses += 1
        assert r.status_code == 429
        # the device that reached the limit lost its id: it is keyed by the locked address now
        assert _login(server, VIEWER, cookies={"usvdash_device": device}).status_code == 429
    max_failures = server.app.state.auth.throttle.max_failures
    assert guesses <= limits.new_devices_per_address * max_failures, guesses


def test_a_log_in_flood_does_not_evict_the_operator_browsers_device_id(
        login_server: LiveServer, monkeypatch: pytest.MonkeyPatch) -> None:
    """1000 log-ins used to push the browser's id out of the 1000 kept; its next log-in then got 429.
    The table is cut to 50 ids here, so that 60 log-ins show it."""
    monkeypatch.setattr(auth_module, "MAX_DEVICES", 50)
    server = login_server
    first = _login(server, OPERATOR)
    device = first.cookies.get("usvdash_device")
    assert first.status_code == 200 and device is not None
    with httpx.Client(base_url=server.base_url, timeout=10.0) as flood:
        for _ in range(60):
            flood.cookies.clear()
            assert flood.post("/api/login", json={"token": VIEWER}).status_code == 200
    for i in range(12):  # someone on the same address locks it
        _login(server, f"flood-guess-{i}")
    assert _login(server, OPERATOR).status_code == 429
    again = _login(server, OPERATOR, cookies={"usvdash_device": device})
    assert again.status_code == 200, again.text
    assert again.cookies.get("usvdash_device") in (None, device)  # the same id, renewed


# ---------------------------------------------------------------- item 7: display names
@pytest.mark.parametrize(("name", "why"), [
    ("\u3164", "visible"), ("\u2800\u2800", "visible"), ("op\u200b", "visible"),
    ("\u0430lice", "mixes scripts"),
])
def test_invisible_and_look_alike_names_get_a_clear_422(login_server: LiveServer, name: str, why: str) -> None:
    r = _login(login_server, OPERATOR, name)
    assert r.status_code == 422 and r.json()["detail"].startswith("name: ") and why in r.json()["detail"], r.text


def test_a_duplicate_display_name_gets_422_but_the_same_browser_may_log_in_again(login_server: LiveServer) -> None:
    first = _login(login_server, OPERATOR, "Harbour Master")
    assert first.status_code == 200
    for same in ("harbour master", "Ｈａｒｂｏｕｒ  Master"):  # case and width folded, spaces collapsed
        r = _login(login_server, OPERATOR2, same)
        assert r.status_code == 422 and "in use" in r.json()["detail"], r.text
    device = first.cookies.get("usvdash_device")
    if device is not None:  # a reload of the same browser keeps its name
        assert _login(login_server, OPERATOR, "Harbour Master", cookies={"usvdash_device": device}).status_code == 200


# ---------------------------------------------------------------- item 7: headers, oracle, idle timer
def test_the_400_403_413_and_429_answers_carry_the_security_headers(limits_server: LiveServer) -> None:
    server = limits_server
    with server.client() as anon:
        host = anon.get("/api/health", headers={"Host": "evil.example"})
        big = anon.post("/api/login", content=b"x" * 20000, headers={"Content-Type": "application/json"})
        assert anon.post("/api/login", json={"token": OPERATOR}).status_code == 200
        csrf = anon.post("/api/estop", headers={"Origin": "http://evil.example"})
        flood = [anon.get("/api/health") for _ in range(30)]
    limited = [r for r in flood if r.status_code == 429]
    assert (host.status_code, big.status_code, csrf.status_code) == (400, 413, 403)
    assert limited
    for r in (host, big, csrf, limited[0]):
        assert "default-src 'self'" in r.headers.get("content-security-policy", ""), r.status_code
        assert r.headers.get("x-content-type-options") == "nosniff" and r.headers.get("x-frame-options") == "DENY"


def test_the_422_for_the_oracle_tracker_names_the_choices_not_internals(login_server: LiveServer) -> None:
    with login_server.client(OPERATOR) as op:
        assert op.post("/api/lease").status_code == 200
        try:
            r = op.put("/api/selection", json={"tracker": "oracle"})
        finally:
            op.delete("/api/lease")
    detail = r.json()["detail"]
    assert r.status_code == 422 and detail.startswith("tracker: 'oracle' is not offered here; choose one of:")
    assert "ground_truth" not in detail and "lambda" not in detail and "world" not in detail


def test_websocket_traffic_refreshes_the_sessions_idle_timer(login_server: LiveServer) -> None:
    server = login_server
    sessions = server.app.state.auth.sessions
    saved = sessions.idle_s
    with httpx.Client(base_url=server.base_url, timeout=10.0) as browser:
        assert browser.post("/api/login", json={"token": OPERATOR2}).status_code == 200
        cookie = browser.cookies["usvdash_session"]
        headers = {"Cookie": f"usvdash_session={cookie}"}
        sessions.idle_s = 2.5
        try:
            with connect(server.ws_url("/ws/control"), additional_headers=headers) as ws:
                end = time.monotonic() + 6.0  # more than twice the idle time, no HTTP request
                while time.monotonic() < end:
                    ws.send(json.dumps({"type": "heartbeat", "t_ms": time.monotonic() * 1000}))
                    time.sleep(0.1)
                assert _closed(ws, 0.3)[0] is None, "the socket's session expired while it was used"
            assert browser.get("/api/status").status_code == 200
        finally:
            sessions.idle_s = saved


# ---------------------------------------------------------------- item 7: sockets
@pytest.mark.parametrize("path", ["/ws/telemetry", "/ws/video"])
def test_a_binary_frame_on_a_text_only_socket_closes_it_with_1003(limits_server: LiveServer, path: str) -> None:
    with connect(limits_server.ws_url(path), additional_headers={"Authorization": f"Bearer {VIEWER}"}) as ws:
        ws.recv(timeout=10)  # it streams
        ws.send(b"\x00\x01binary")
        code, _ = _closed(ws)
    assert code == 1003


def test_sockets_are_capped_per_client_and_in_total(limits_server: LiveServer) -> None:
    server = limits_server
    deadline = time.monotonic() + 5
    while server.app.state.connections.count() and time.monotonic() < deadline:
        time.sleep(0.05)  # the sockets of the tests before have gone
    opened: list[ClientConnection] = []
    try:
        for _ in range(3):
            opened.append(connect(server.ws_url("/ws/telemetry"), additional_headers=_bearer(VIEWER)))
        for ws in opened:
            ws.recv(timeout=10)
        fourth = connect(server.ws_url("/ws/telemetry"), additional_headers=_bearer(VIEWER))
        code, reason = _closed(fourth)
        assert code == 1013 and "api.limits.max_sockets_per_client" in reason, (code, reason)
        for _ in range(2):
            opened.append(connect(server.ws_url("/ws/telemetry"), additional_headers=_bearer(OPERATOR)))
        sixth = connect(server.ws_url("/ws/telemetry"), additional_headers=_bearer(OPERATOR2))
        code, reason = _closed(sixth)
        assert code == 1013 and "api.limits.max_sockets_total" in reason, (code, reason)
        assert all(_closed(ws, 0.2)[0] is None for ws in opened), "the sockets under the cap stay open"
    finally:
        for ws in opened:
            ws.close()


def test_a_viewer_without_acks_holds_kilobytes_in_flight_and_gets_fresh_frames_after_a_pause(
        limits_server: LiveServer) -> None:
    """It used to queue 2.7 MB and get 236 frames 10 s old after a 10 s pause. What the server
    holds for it is its send buffer; what the client's kernel holds is its receive buffer (64 KiB
    here, the client's choice)."""
    server = limits_server
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 65536)  # the client's own buffer: modest
    sock.connect(("127.0.0.1", server.port))
    with connect(server.ws_url("/ws/video"), sock=sock, additional_headers=_bearer(VIEWER), max_size=2**24,
                 max_queue=1) as ws:
        for _ in range(5):
            ws.recv(timeout=10)
        stats = next(s for s in server.app.state.viewers.values() if not s.adaptive)
        time.sleep(0.5)
        sent_before = stats.bytes_sent
        time.sleep(5.0)  # the viewer reads nothing
        queued_bytes = stats.bytes_sent - sent_before
        stale = 0
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            message = ws.recv(timeout=10)
            assert isinstance(message, bytes)
            n = int.from_bytes(message[:4], "little")
            age_s = time.time() - json.loads(message[4:4 + n])["t_wall_s"]
            if age_s < 1.0:
                break
            stale += 1
    print(f"non-ack viewer: {queued_bytes} B sent in a 5 s pause, {stale} stale frames after it")
    assert queued_bytes < 1_000_000, queued_bytes
    assert stale <= 40, stale  # about (2 x 64 KiB + 2 x 64 KiB + 64 KiB) / 14 KB frames in flight


# ---------------------------------------------------------------- rate limits
def test_open_routes_get_429_with_a_reason_and_retry_after_past_the_clients_limit(limits_server: LiveServer) -> None:
    time.sleep(2.5)  # the bucket is full again after the tests before
    with limits_server.client() as anon:
        codes = [anon.get("/api/health") for _ in range(30)]
    refused = [r for r in codes if r.status_code == 429]
    assert [r.status_code for r in codes[:10]] == [200] * 10 and len(refused) >= 15
    assert "api.limits" in refused[0].json()["detail"] and int(refused[0].headers["Retry-After"]) >= 1
    time.sleep(0.5)  # 5 per second come back
    with limits_server.client() as anon:
        assert anon.get("/api/health").status_code == 200
    with limits_server.client(VIEWER) as viewer:  # routes that need a credential are not these
        assert all(viewer.get("/api/status").status_code == 200 for _ in range(30))


def test_a_socket_flooding_one_message_kind_is_closed_and_the_estop_still_works(limits_server: LiveServer) -> None:
    server = limits_server
    with server.client(OPERATOR) as op:
        assert op.post("/api/reset", json={"confirm": True}).status_code == 200
    with connect(server.ws_url("/ws/control"), additional_headers={"Authorization": f"Bearer {OPERATOR}"}) as ws:
        for _ in range(200):
            ws.send(json.dumps({"type": "estop"}))  # never limited
        assert _closed(ws, 0.5)[0] is None
        for _ in range(200):
            try:
                ws.send(json.dumps({"type": "heartbeat"}))
            except ConnectionClosed:
                break
        code, reason = _closed(ws)
    assert code == 1008 and "heartbeat" in reason and "api.limits" in reason, (code, reason)
    with server.client(OPERATOR) as op:
        assert op.get("/api/status").json()["estop"] is True
        assert op.post("/api/reset", json={"confirm": True}).status_code == 200
