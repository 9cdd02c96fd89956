"""Origin and Host parsing: what counts as this server's own page."""

from __future__ import annotations

import pytest

from usvdash.api.origins import allowed_host_names, origin_ok, parse_origin, split_host


def _scope(host: str, origin: str | None = None, scheme: str = "http") -> dict:
    headers = [(b"host", host.encode())] + ([(b"origin", origin.encode())] if origin else [])
    return {"type": "http", "scheme": scheme, "headers": headers}


@pytest.mark.parametrize(("host", "expected"), [
    ("example.org", ("example.org", None)), ("Example.org:8000", ("example.org", 8000)),
    ("[::1]:8000", ("::1", 8000)), ("::1", ("::1", None)), ("x:99999", ("x", -1)), ("x:ab", ("x", -1)),
])
def test_split_host(host: str, expected: tuple[str, int | None]) -> None:
    assert split_host(host) == expected


@pytest.mark.parametrize(("origin", "allowed"), [
    ("http://127.0.0.1:8000", True), ("http://127.0.0.1:8001", False), ("https://127.0.0.1:8000", False),
    ("http://localhost:8000", False), ("null", False), ("http://127.0.0.1:8000/path", False),
    ("http://user@127.0.0.1:8000", False), ("javascript:alert(1)", False),
])
def test_an_origin_must_match_scheme_host_and_port(origin: str, allowed: bool) -> None:
    assert origin_ok(_scope("127.0.0.1:8000", origin), [])[0] is allowed


def test_default_ports_configured_origins_and_websocket_schemes() -> None:
    assert origin_ok(_scope("dash.example", "https://dash.example", scheme="https"), [])[0]
    assert origin_ok(_scope("dash.example:443", "https://dash.example", scheme="wss"), [])[0]
    assert origin_ok(_scope("127.0.0.1:8000", "https://ops.example"), ["https://ops.example:443"])[0]
    assert origin_ok(_scope("127.0.0.1:8000"), [])[0]  # no Origin: a program; callers decide
    assert parse_origin("ftp://x") is None


def test_allowed_host_names() -> None:
    assert allowed_host_names("127.0.0.1", []) == {"localhost", "127.0.0.1", "::1"}
    assert "boat.lan" in allowed_host_names("0.0.0.0", ["boat.lan:8000"])
    assert "0.0.0.0" not in allowed_host_names("0.0.0.0", [])
    assert "192.168.1.5" in allowed_host_names("192.168.1.5", [])
