"""Sessions and the credential throttle: lifetimes and bounded tables, on a fake clock."""

from __future__ import annotations

from typing import Any

import pytest

from usvdash.api.sessions import SessionStore
from usvdash.api.throttle import CredentialThrottle, Throttled


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_session_ends_after_its_idle_time_and_after_its_absolute_lifetime() -> None:
    clock = Clock()
    store = SessionStore(idle_s=10, max_s=30, clock=clock)
    sid, principal = store.create("operator")
    for _ in range(5):  # used every 5 s: never idle, but ...
        clock.t += 5
        assert store.get(sid) == principal
    clock.t += 5  # ... 30 s after log-in it ends anyway
    assert store.get(sid) is None
    assert store.expire() == [principal]
    _, p2 = store.create("viewer")
    clock.t += 10
    assert store.expire() == [p2] and len(store) == 0


def test_the_session_table_is_bounded_and_drops_the_least_recently_used() -> None:
    store = SessionStore(max_sessions=3, clock=Clock())
    ids = [store.create("viewer")[0] for _ in range(3)]
    store.get(ids[0])
    store.create("viewer")
    assert len(store) == 3 and store.get(ids[1]) is None and store.get(ids[0]) is not None
    assert len(store.expire()) == 1


def test_the_throttle_blocks_a_key_for_the_window_then_forgets_it() -> None:
    clock = Clock()
    throttle = CredentialThrottle(max_failures=3, window_s=60, clock=clock)
    for _ in range(3):
        throttle.check("addr:a")
        throttle.failed("addr:a")
    with pytest.raises(Throttled, match="retry in 60 s"):
        throttle.check("addr:a")
    throttle.check("device:b")  # another key is not affected
    clock.t += 61
    throttle.check("addr:a")
    throttle.prune()
    assert len(throttle) == 0


def test_the_throttle_table_is_bounded() -> None:
    throttle = CredentialThrottle(max_failures=3, window_s=60, max_keys=100, clock=Clock())
    for i in range(1000):
        throttle.failed(f"addr:{i}")
    assert len(throttle) == 100


def test_uvicorn_believes_proxy_headers_only_from_configured_proxies() -> None:
    from usvdash.api.server_options import uvicorn_options
    from usvdash.config import load_settings

    assert uvicorn_options(load_settings())["proxy_headers"] is False
    overrides: dict[str, Any] = {"api.trusted_proxies": ["10.0.0.5"]}
    behind = uvicorn_options(load_settings(**overrides))
    assert behind["proxy_headers"] is True and behind["forwarded_allow_ips"] == ["10.0.0.5"]
