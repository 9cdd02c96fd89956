"""``serve --foxglove``: the recorded topics on a real Foxglove WebSocket server (127.0.0.1).

A client speaks Foxglove's WebSocket protocol: it reads the server's channel advertisements,
subscribes to one, and gets the recorder's messages as binary ``messageData`` frames.
"""

from __future__ import annotations

import json
import struct
import time
from typing import Any

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from usvdash.config import RecordingSettings
from usvdash.errors import ConfigError
from usvdash.recording import PeriodItem, Recorder
from usvdash.recording import records as R
from usvdash.recording.foxglove_live import FoxgloveLive
from usvdash.types import NavState, Setpoint, Thrust, Wrench

SUBPROTOCOL: Any = "foxglove.sdk.v1"  # the SDK's own; the front also takes foxglove.websocket.v1 or none


def _period(t_s: float) -> PeriodItem:
    return PeriodItem(t_s=t_s, nav=NavState(t_s=t_s, psi_rad=0.1), setpoint=Setpoint(0.2, 1.0), frame_t_s=None,
                      controller="lqr", wrench=Wrench(3.0, 1.0), thrust=Thrust(1.5, 2.5), mode="auto", reason="",
                      saturated=False)


def test_the_recorded_topics_stream_live_to_a_foxglove_client() -> None:
    live = FoxgloveLive(port=0)
    recorder = Recorder(RecordingSettings(), kind="live", now_s=lambda: 0.0, files=False, taps=[live])
    try:
        with connect(f"ws://127.0.0.1:{live.port}", subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
            channels: dict[str, dict[str, Any]] = {}
            deadline = time.monotonic() + 10
            while len(channels) < len(R.TOPICS) and time.monotonic() < deadline:
                msg = ws.recv(timeout=5)
                if isinstance(msg, str):
                    data = json.loads(msg)
                    if data.get("op") == "advertise":
                        channels.update({c["topic"]: c for c in data["channels"]})
            assert set(channels) == {t.name for t in R.TOPICS}
            thrust = channels[R.THRUST.name]
            assert thrust["schemaName"] == "usvdash.Thrust" and thrust["encoding"] == "json"
            assert channels[R.IMAGE.name]["schemaName"] == "foxglove.CompressedImage"
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": thrust["id"]}]}))
            time.sleep(0.3)  # the subscription reaches the server's channel before we log
            got: list[dict[str, Any]] = []
            deadline = time.monotonic() + 10
            k = 0
            while not got and time.monotonic() < deadline:
                recorder.period(_period(0.02 * k))
                k += 1
                try:
                    msg = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                if isinstance(msg, bytes) and msg[0] == 0x01:  # messageData
                    sub_id, _log_time = struct.unpack_from("<IQ", msg, 1)
                    assert sub_id == 7
                    got.append(json.loads(msg[13:]))
            assert got and got[0]["left_n"] == 1.5 and got[0]["right_n"] == 2.5
    finally:
        recorder.close()
    assert recorder.files == []  # files=False: nothing on disk


def test_the_foxglove_server_refuses_a_non_loopback_host() -> None:
    with pytest.raises(ConfigError, match="loopback"):
        FoxgloveLive(port=0, host="0.0.0.0")


@pytest.mark.parametrize("subprotocols", [["foxglove.websocket.v1"], None])
def test_the_older_subprotocol_or_none_gets_the_advertisements(subprotocols: list[Any] | None) -> None:
    """Foxglove Studio 1.x, Lichtblick before December 2025 and ws-protocol clients ask for
    ``foxglove.websocket.v1``; the SDK alone answers them 400, its front relays them."""
    live = FoxgloveLive(port=0)
    try:
        with connect(f"ws://127.0.0.1:{live.port}", subprotocols=subprotocols, open_timeout=10) as ws:
            assert ws.subprotocol == (subprotocols[0] if subprotocols else None)
            topics: set[str] = set()
            deadline = time.monotonic() + 10
            while len(topics) < len(R.TOPICS) and time.monotonic() < deadline:
                msg = ws.recv(timeout=5)
                if isinstance(msg, str) and json.loads(msg).get("op") == "advertise":
                    topics |= {c["topic"] for c in json.loads(msg)["channels"]}
            assert topics == {t.name for t in R.TOPICS}
        with pytest.raises(InvalidStatus, match="400"):  # the SDK's own port: sdk.v1 only
            connect(f"ws://127.0.0.1:{live.sdk_port}", subprotocols=[Subprotocol("foxglove.websocket.v1")],
                    open_timeout=10)
    finally:
        live.close()


def test_a_taken_port_is_a_clear_error() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(ConfigError, match="foxglove_port"):
            FoxgloveLive(port=int(s.getsockname()[1]))
