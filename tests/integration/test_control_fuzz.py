"""A hypothesis fuzzer on /ws/control: whatever an operator sends, the socket never closes abnormally.

Allowed closes are the documented ones (docs/api.md): 1003 (binary frame), 1008 (the client's own
rate limit), 1009 (too big), 1013 (try again later: everyone's rate or the socket caps, which a
fuzzer that opens a socket per example can reach);
everything else must leave the socket open (a reply or silence). Bounded in examples and time.
"""

from __future__ import annotations

import json
import time

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from .conftest import OPERATOR, LiveServer

ALLOWED_CLOSES = {1003, 1008, 1009, 1013}
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                    st.text(max_size=5), st.booleans(), st.none())
json_values = st.recursive(st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=20)),
                           lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)
messages = st.one_of(
    st.fixed_dictionaries({"type": st.sampled_from(["heartbeat", "manual", "estop", "warp", ""])},
                          optional={"surge": numbers, "yaw": numbers, "extra": json_values})
    .map(lambda m: json.dumps(m, allow_nan=True)),
    json_values.map(lambda v: json.dumps(v, allow_nan=True)),
    st.text(max_size=200),
    st.binary(max_size=64),
    st.just("x" * 5000),
)


def test_random_operator_messages_never_close_the_control_socket_abnormally(live_server: LiveServer) -> None:
    url, headers = live_server.ws_url("/ws/control"), {"Authorization": f"Bearer {OPERATOR}"}
    start = time.monotonic()
    outcomes: dict[str | int, int] = {"open": 0, **{c: 0 for c in ALLOWED_CLOSES}}

    @given(batch=st.lists(messages, min_size=1, max_size=5))
    @settings(max_examples=100, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    def check(batch: list[str | bytes]) -> None:
        if time.monotonic() - start > 30:
            return
        with connect(url, additional_headers=headers, max_size=2**20) as ws:
            try:
                for message in batch:
                    ws.send(message)
                ws.send(json.dumps({"type": "heartbeat"}))
                while True:  # drain replies; silence for 0.1 s means the socket is still fine
                    ws.recv(timeout=0.1)
            except TimeoutError:
                outcomes["open"] += 1
            except ConnectionClosed as exc:
                code = exc.rcvd.code if exc.rcvd else None
                assert code in ALLOWED_CLOSES, f"abnormal close {code} after {batch!r}"
                outcomes[code] += 1

    check()
    print("control fuzz outcomes:", outcomes)
    assert outcomes["open"] > 0 and outcomes[1003] > 0
    with live_server.client(OPERATOR) as op:
        op.post("/api/reset", json={"confirm": True})
        assert op.get("/api/status").status_code == 200
