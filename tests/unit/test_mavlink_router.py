"""The MAVLink router on loopback: bytes unchanged, broadcasts everywhere, targeted messages routed.

Three pymavlink peers (an autopilot 1/1, a camera 1/100, a station 255/190), each on its own
router endpoint (``udpin`` on the router, ``udpout`` on the peer).
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest

from usvdash.errors import ConfigError
from usvdash.mavlink.link import mavutil
from usvdash.mavlink.router import MavlinkRouter


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def drain(conn: Any, window_s: float) -> list[Any]:
    got, end = [], time.monotonic() + window_s
    while time.monotonic() < end:
        msg = conn.recv_match(blocking=True, timeout=0.05)
        if msg is not None and msg.get_type() != "BAD_DATA":
            got.append(msg)
    return got


@pytest.fixture
def bus() -> Iterator[tuple[MavlinkRouter, dict[str, Any]]]:
    mu = mavutil()
    ports = {name: free_udp_port() for name in ("autopilot", "camera", "station")}
    router = MavlinkRouter([f"udpin:127.0.0.1:{p}" for p in ports.values()])
    ids = {"autopilot": (1, 1), "camera": (1, 100), "station": (255, 190)}
    peers = {name: mu.mavlink_connection(f"udpout:127.0.0.1:{ports[name]}", source_system=ids[name][0],
                                         source_component=ids[name][1], dialect="ardupilotmega")
             for name in ports}
    try:
        for conn in peers.values():  # each endpoint hears its peer once
            conn.mav.heartbeat_send(6, 8, 0, 0, 4)
        drain(peers["station"], 0.3)
        yield router, peers
    finally:
        router.close()
        for conn in peers.values():
            conn.close()


def test_broadcasts_reach_every_other_endpoint_bytes_unchanged(
        bus: tuple[MavlinkRouter, dict[str, Any]]) -> None:
    router, peers = bus
    peers["autopilot"].mav.attitude_send(1234, 0.1, 0.2, 0.3, 0.0, 0.0, 0.5)
    sent = peers["autopilot"].mav.attitude_encode(1234, 0.1, 0.2, 0.3, 0.0, 0.0, 0.5)
    for name in ("camera", "station"):
        got = [m for m in drain(peers[name], 0.5) if m.get_type() == "ATTITUDE"]
        assert len(got) == 1, name
        assert (got[0].get_srcSystem(), got[0].get_srcComponent()) == (1, 1)  # not rewritten
        assert got[0].time_boot_ms == sent.time_boot_ms and got[0].yawspeed == pytest.approx(0.5)
    assert not [m for m in drain(peers["autopilot"], 0.3) if m.get_type() == "ATTITUDE"]


def test_a_command_goes_only_to_the_component_it_is_for(
        bus: tuple[MavlinkRouter, dict[str, Any]]) -> None:
    router, peers = bus
    peers["station"].mav.command_long_send(1, 100, 2010, 0, 0, 0, 0, 0, 0, 0, 0)  # STOP_TRACKING
    assert [m.command for m in drain(peers["camera"], 0.5) if m.get_type() == "COMMAND_LONG"] == [2010]
    assert not [m for m in drain(peers["autopilot"], 0.3) if m.get_type() == "COMMAND_LONG"]
    # for the autopilot: the autopilot only
    peers["station"].mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
    assert [m.command for m in drain(peers["autopilot"], 0.5) if m.get_type() == "COMMAND_LONG"] == [512]
    assert not [m for m in drain(peers["camera"], 0.3) if m.get_type() == "COMMAND_LONG"]
    # a system never heard: everywhere (discovery must work before anything is heard)
    peers["station"].mav.command_long_send(7, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
    assert any(m.get_type() == "COMMAND_LONG" for m in drain(peers["autopilot"], 0.5))


def test_bad_endpoints_are_refused_by_name() -> None:
    with pytest.raises(ConfigError, match="at least two endpoints"):
        MavlinkRouter(["udpin:127.0.0.1:0"])
    with pytest.raises(ConfigError, match="given twice"):
        MavlinkRouter(["udpin:127.0.0.1:14999", "udpin:127.0.0.1:14999"])
    with pytest.raises(ConfigError, match="router endpoint 'udpout:127.0.0.1:port'"):
        MavlinkRouter(["udpin:127.0.0.1:0", "udpout:127.0.0.1:port"])


def test_the_command_line_relays_until_sigterm() -> None:
    """``python -m usvdash.mavlink.router A B``: a real process, stopped by SIGTERM (exit 0)."""
    mu = mavutil()
    a, b = free_udp_port(), free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "usvdash.mavlink.router", f"udpin:127.0.0.1:{a}",
                             f"udpin:127.0.0.1:{b}"], stderr=subprocess.PIPE, text=True)
    one = mu.mavlink_connection(f"udpout:127.0.0.1:{a}", source_system=1, source_component=1)
    two = mu.mavlink_connection(f"udpout:127.0.0.1:{b}", source_system=255, source_component=190)
    try:
        heard = None
        deadline = time.monotonic() + 20  # the interpreter's start on a loaded machine
        while heard is None and time.monotonic() < deadline:
            one.mav.heartbeat_send(10, 3, 0, 0, 3)
            two.mav.heartbeat_send(6, 8, 0, 0, 4)
            heard = two.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
        assert heard is not None and heard.get_srcSystem() == 1
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        one.close()
        two.close()
    bad = subprocess.run([sys.executable, "-m", "usvdash.mavlink.router", "udpin:127.0.0.1:0"],
                         capture_output=True, text=True, timeout=60, check=False)
    assert bad.returncode == 2
    assert bad.stderr.strip() == "error: router: needs at least two endpoints, got ['udpin:127.0.0.1:0']"
