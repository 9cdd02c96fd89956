"""Stream rates as Rover grants them, and links that outlive their autopilot (127.0.0.1 peers)."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from tests.unit.mavlink_peer import Peer
from tests.waiting import until
from usvdash.mavlink.link import MavlinkLink, mavutil
from usvdash.mavlink.origin import origin_from_home, valid_latlon
from usvdash.mavlink.streams import StreamRates


def test_a_denied_rate_is_asked_lower_and_a_silent_stream_again() -> None:
    """50 Hz DENIED (Rover's loop limit) -> 40 Hz accepted; a granted stream that arrives at a
    quarter of its rate (intervals reset at boot) is asked again; one never sent is given up."""
    peer = Peer(max_rate_hz=40.0)
    link = MavlinkLink(peer.url)
    streams = StreamRates(link, {"ATTITUDE": 50.0, "DISTANCE_SENSOR": 20.0}, settle_s=0.5)
    try:
        peer.wait_known()
        streams.tick()
        att = streams.state("ATTITUDE")
        assert att.result == "MAV_RESULT_DENIED" and att.asked_hz == pytest.approx(40.0)
        streams.tick()
        assert att.granted_hz == pytest.approx(40.0) and att.result == "MAV_RESULT_ACCEPTED"
        mav = peer.mavlink
        asks = [m.param2 for m in peer.messages("COMMAND_LONG")
                if m.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL and int(m.param1) == 30]
        assert asks == pytest.approx([1e6 / 50, 1e6 / 40])
        for i in range(6):  # 10 Hz arrives where 40 Hz was granted
            peer.send("attitude", i * 100, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            time.sleep(0.1)
        streams.tick()
        assert att.accepted_asks == 2  # asked again
        for _ in range(4):  # DISTANCE_SENSOR: accepted, never sent (no rangefinder)
            time.sleep(0.55)
            streams.tick()
        assert "DISTANCE_SENSOR" in streams.refused
        assert streams.state("DISTANCE_SENSOR").result.startswith("accepted but never sent")
    finally:
        streams.close()
        link.close()
        peer.close()


def test_a_new_connection_forgets_every_answer() -> None:
    peer = Peer()
    link = MavlinkLink(peer.url)
    streams = StreamRates(link, {"ATTITUDE": 20.0})
    try:
        peer.wait_known()
        streams.tick()
        assert streams.acknowledged == {"ATTITUDE"}
        link.generation += 1  # what a reconnect does
        streams.tick()
        assert streams.resets == 1 and streams.acknowledged == {"ATTITUDE"}
        assert streams.state("ATTITUDE").asks == 1  # the new state asked once
    finally:
        streams.close()
        link.close()
        peer.close()


def test_origin_checks() -> None:
    assert not valid_latlon(0.0, 0.0) and not valid_latlon(float("nan"), 1.0) and valid_latlon(0.0, 1e-7)
    assert origin_from_home(51.5, -0.1, float("nan"), float("nan")) is None  # Rover before its origin
    lat, lon = origin_from_home(51.5, -0.1, 0.0, 0.0) or (0.0, 0.0)
    assert (lat, lon) == pytest.approx((51.5, -0.1))


class TcpAutopilot:
    """A TCP listener on 127.0.0.1 that accepts one client and sends heartbeats to it."""

    def __init__(self, port: int) -> None:
        self.server = socket.socket()
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(("127.0.0.1", port))
        self.server.listen(1)
        self.server.settimeout(5.0)
        self.mav = mavutil().mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.client: socket.socket | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        self.client, _ = self.server.accept()
        while not self._stop.wait(0.05):
            msg = self.mav.heartbeat_encode(11, 3, 1, 4, 4)
            try:
                self.client.sendall(msg.pack(self.mav))
            except OSError:
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(6)
        if self.client is not None:
            self.client.close()
        self.server.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_tcp_link_waits_for_the_autopilot_and_reconnects_after_eof(capfd: pytest.CaptureFixture[str]) -> None:
    port = free_port()
    link = MavlinkLink(f"tcp:127.0.0.1:{port}")  # nobody listens yet: no exception
    try:
        assert not link.connected and link.connect_error
        time.sleep(2.0)
        assert link.connect_attempts <= 2.0 / 0.2 + 1  # a growing pause, not a busy loop
        ap = TcpAutopilot(port)
        until(lambda: link.count("HEARTBEAT") >= 2, 6.0)
        assert link.generation == 1
        ap.close()  # the autopilot goes away (EOF), then comes back
        time.sleep(1.0)
        attempts = link.connect_attempts
        time.sleep(1.0)
        assert link.connect_attempts - attempts <= 3
        ap = TcpAutopilot(port)
        before = link.count("HEARTBEAT")
        until(lambda: link.count("HEARTBEAT") > before + 2, 6.0)
        assert link.generation == 2
        ap.close()
    finally:
        link.close()
    assert "EOF on TCP socket" not in capfd.readouterr().out


def test_a_parameter_is_read_by_name_and_an_unanswered_one_is_none() -> None:
    peer = Peer(params={"SERVO1_FUNCTION": 26.0, "SERVO3_FUNCTION": 70.0})
    link = MavlinkLink(peer.url)
    try:
        assert link.read_param("SERVO3_FUNCTION", timeout_s=1.0) == 70.0
        assert link.read_param("SERVO1_FUNCTION", timeout_s=1.0) == 26.0
        assert link.read_param("NO_SUCH_PARAM", timeout_s=0.2, tries=2) is None
        asked = [m for m in peer.messages("PARAM_REQUEST_READ") if "NO_SUCH" in str(m.param_id)]
        assert len(asked) == 2  # asked again once per try
    finally:
        link.close()
        peer.close()
