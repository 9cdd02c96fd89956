"""Actuators: the registry, the sim actuator, and VESC-over-CAN on python-can's virtual bus.

The CAN frames are decoded by a second Bus on the same virtual channel through cantools and a
DBC written here from the VESC protocol, so the framing is checked independently of our encoder.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import can
import cantools
import pytest

from usvdash.control.actuators import Actuator, actuator_names, make_actuator
from usvdash.control.actuators.can import VescCanActuator
from usvdash.control.actuators.mavlink import MavlinkActuator
from usvdash.control.actuators.sim import SimActuator
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.types import Thrust

# VESC CAN_PACKET_SET_CURRENT (1) to controllers 1 and 2: extended ids 0x101, 0x102
# (bit 31 marks an extended id in a DBC). Big-endian (@0) signed (-) int32 in mA.
VESC_DBC = """
VERSION ""
BU_: USV VESC
BO_ 2147483905 SetCurrent1: 4 USV
 SG_ current_ma : 7|32@0- (1,0) [-2147483648|2147483647] "mA" VESC
BO_ 2147483906 SetCurrent2: 4 USV
 SG_ current_ma : 7|32@0- (1,0) [-2147483648|2147483647] "mA" VESC
"""
_channels = itertools.count()


@pytest.fixture()
def channel() -> str:
    return f"usvdash-test-{next(_channels)}"


@pytest.fixture()
def db() -> cantools.database.Database:
    database = cantools.database.load_string(VESC_DBC, "dbc")
    assert isinstance(database, cantools.database.Database)
    return database


def collect(rx: can.BusABC, duration_s: float) -> list[can.Message]:
    frames = []
    deadline = time.monotonic() + duration_s
    while (left := deadline - time.monotonic()) > 0:
        msg = rx.recv(timeout=left)
        if msg is not None:
            frames.append(msg)
    return frames


def drain(rx: can.BusABC) -> None:
    while rx.recv(timeout=0) is not None:
        pass


def decode(db: cantools.database.Database, frames: list[can.Message]) -> list[tuple[int, float]]:
    """(controller id, current in A) per frame."""
    out = []
    for msg in frames:
        assert msg.is_extended_id
        assert msg.arbitration_id >> 8 == 1  # CAN_PACKET_SET_CURRENT
        signals = db.decode_message(msg.arbitration_id, bytes(msg.data), force_extended_id=True)
        assert isinstance(signals, dict)
        ma = signals["current_ma"]
        assert isinstance(ma, int | float)
        out.append((msg.arbitration_id & 0xFF, ma / 1000.0))
    return out


def make_can(channel: str, **kw: object) -> VescCanActuator:
    params = dict(
        channel=channel, interface="virtual", left_id=1, right_id=2, max_current_a=10.0, n_per_a=2.0
    )
    act = make_actuator("can", **(params | kw))
    assert isinstance(act, VescCanActuator)
    return act


def test_registry_lists_and_rejects_unknown() -> None:
    assert actuator_names() == ["can", "mavlink", "sim"]
    with pytest.raises(UnknownNameError, match="'vesc' unknown; choose one of: can, mavlink, sim"):
        make_actuator("vesc")
    with pytest.raises(ConfigError, match="'sim' has no parameter 'wrld'; choose from: world"):
        make_actuator("sim", wrld=None)


def test_sim_actuator_stores_command_and_stops() -> None:
    act = make_actuator("sim", world=None)
    assert isinstance(act, Actuator)
    assert isinstance(act, SimActuator)
    assert act.command == Thrust.zero()
    act.send(Thrust(12.0, -3.0))
    assert act.command == Thrust(12.0, -3.0)
    act.send(Thrust(math.nan, 5.0))
    assert act.command == Thrust.zero()
    act.send(Thrust(4.0, 4.0))
    act.stop()
    act.stop()
    assert act.command == Thrust.zero()


def test_can_frames_decode_to_commanded_current_at_about_50_hz(channel: str, db: cantools.database.Database) -> None:
    rx = can.Bus(channel=channel, interface="virtual")
    act = make_can(channel)
    try:
        assert isinstance(act, Actuator)
        act.send(Thrust(10.0, -4.0))  # 5 A left, -2 A right
        time.sleep(0.05)
        drain(rx)
        frames = decode(db, collect(rx, 0.4))
    finally:
        act.close()
        rx.shutdown()
    left = [a for cid, a in frames if cid == 1]
    right = [a for cid, a in frames if cid == 2]
    assert set(left) == {5.0} and set(right) == {-2.0}
    assert 8 <= len(left) <= 24  # ~50 Hz over 0.4 s (20), loose for a shared 2-core machine


def test_can_command_expires_to_zero_without_send(channel: str, db: cantools.database.Database) -> None:
    rx = can.Bus(channel=channel, interface="virtual")
    act = make_can(channel, expiry_s=0.5)
    try:
        act.send(Thrust(6.0, 6.0))
        time.sleep(0.6)
        drain(rx)
        frames = decode(db, collect(rx, 0.2))
        assert act.currents_a == (0.0, 0.0)
    finally:
        act.close()
        rx.shutdown()
    assert frames, "the resend thread must keep sending (zeros) after expiry"
    assert all(a == 0.0 for _, a in frames)


def test_can_stop_sends_zero_immediately_and_is_idempotent(channel: str, db: cantools.database.Database) -> None:
    rx = can.Bus(channel=channel, interface="virtual")
    act = make_can(channel, resend_hz=2.0)  # slow resend: the zero must come from stop() itself
    try:
        act.send(Thrust(8.0, 8.0))
        time.sleep(0.05)
        drain(rx)
        act.stop()
        # python-can's virtual bus delivers on send: the zero is there as stop() returns, long
        # before the next resend (0.5 s away), so it came from stop() itself.
        first = rx.recv(timeout=0.0)
        assert first is not None
        second = rx.recv(timeout=0.0)
        assert second is not None
        assert {cid: a for cid, a in decode(db, [first, second])} == {1: 0.0, 2: 0.0}
        act.stop()
    finally:
        act.close()
        act.close()
        act.stop()  # safe after close too
        rx.shutdown()


def test_can_values_are_clamped_and_sides_can_be_inverted(channel: str, db: cantools.database.Database) -> None:
    rx = can.Bus(channel=channel, interface="virtual")
    act = make_can(channel, max_current_a=10.0, n_per_a=2.0, invert_right=True)
    try:
        assert act.currents_for(Thrust(1000.0, 1000.0)) == (10.0, -10.0)
        assert act.currents_for(Thrust(-1000.0, math.inf)) == (0.0, 0.0)
        act.send(Thrust(-500.0, 3.0))
        time.sleep(0.05)
        drain(rx)
        frames = decode(db, collect(rx, 0.1))
    finally:
        act.close()
        rx.shutdown()
    assert {cid: a for cid, a in frames} == {1: -10.0, 2: -1.5}


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"left_id": 300}, "can.left_id must be an integer 0..255, got 300"),
        ({"right_id": 1}, "must differ"),
        ({"max_current_a": -1.0}, r"can.max_current_a must be in \(0, 500.0\], got -1.0"),
        ({"n_per_a": math.nan}, "can.n_per_a must be in"),
    ],
)
def test_can_rejects_bad_parameters(channel: str, kw: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        make_can(channel, **kw)


def test_can_unopenable_interface_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="cannot open interface 'socketcan' channel 'nocan9'"):
        make_actuator("can", channel="nocan9", interface="socketcan")


def test_mavlink_rc_override_over_real_udp() -> None:
    """A GCS-style link to a stand-in autopilot: a pymavlink socket on 127.0.0.1."""
    pytest.importorskip("pymavlink.mavutil")
    from usvdash.mavlink.link import mavutil as mavlink2

    mavutil = mavlink2()  # MAVLink 2 framing, as the actuator's link speaks
    autopilot = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="ardupilotmega", source_system=1)
    port = autopilot.port.getsockname()[1]
    act = make_actuator(
        "mavlink", connection=f"udpout:127.0.0.1:{port}", max_thrust_n=50.0, expiry_s=0.3,
        manage_modes=False, link_timeout_s=60.0,  # the stand-in sends one heartbeat, below
    )
    assert isinstance(act, MavlinkActuator)

    def sticks_become(expected: tuple[int, int], timeout_s: float = 1.0) -> Any:
        """Read overrides until (CH1, CH3) == expected (older ones wait in the UDP buffer)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = autopilot.recv_match(type="RC_CHANNELS_OVERRIDE", blocking=True, timeout=0.2)
            if msg is not None and (msg.chan1_raw, msg.chan3_raw) == expected:
                return msg
        pytest.fail(f"no RC override with (CH1, CH3) = {expected} within {timeout_s} s")

    try:
        heartbeat = autopilot.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        assert heartbeat is not None and heartbeat.get_srcSystem() == 255
        assert heartbeat.type == mavutil.mavlink.MAV_TYPE_GCS
        autopilot.mav.heartbeat_send(11, 3, 1, 0, 4)  # heard from: thrust is not withheld
        deadline = time.monotonic() + 2.0
        while act.link.count("HEARTBEAT") == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        sticks_become((1500, 1500))  # neutral before any command
        act.send(Thrust(50.0, 0.0))  # left only: half throttle, turn right (steering > 0)
        msg = sticks_become((1700, 1700))
        assert msg.chan2_raw == 65535 and msg.target_system == 1  # other sticks untouched
        act.send(Thrust(-1e6, -1e6))  # clipped to full reverse, no steering
        sticks_become((1500, 1100))
        act.send(Thrust(0.0, 25.0))  # right only: turn left (steering < 0)
        sticks_become((1400, 1600))
        time.sleep(0.4)  # past expiry_s without send(): neutral sticks
        assert act.pwm_us == (1500, 1500)
        act.send(Thrust(20.0, 40.0))
        act.stop()
        assert act.pwm_us == (1500, 1500)
    finally:
        act.close()
        act.close()
        autopilot.close()
    with pytest.raises(ConfigError, match="mavlink.steer_channel must be 1..8, got 9"):
        make_actuator("mavlink", connection=f"udpout:127.0.0.1:{port}", steer_channel=9)


def test_resender_survives_write_errors_and_expires() -> None:
    from usvdash.control.actuators.resend import CommandResender

    written: list[int] = []

    def flaky_write(command: int) -> None:
        if len(written) % 3 == 1:
            written.append(-1)
            raise OSError("link down")
        written.append(command)

    resender = CommandResender(flaky_write, 0, rate_hz=100.0, expiry_s=0.3, name="test-resend")
    try:
        resender.set(7)
        assert resender.current() == 7
        deadline = time.monotonic() + 5.0  # bounded; a busy machine only makes it slower
        while (resender.write_errors < 2 or 7 not in written) and time.monotonic() < deadline:
            time.sleep(0.01)
        while resender.current() != 0 and time.monotonic() < deadline:  # expiry
            time.sleep(0.01)
        assert resender.current() == 0
        while [w for w in written if w != -1][-1] != 0 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        resender.close()
    assert resender.write_errors >= 2  # errors were counted, and the thread kept going:
    sent = [w for w in written if w != -1]  # -1 marks a write that failed
    assert 7 in sent and sent[-1] == 0  # it sent the command, then zero after expiry
    n = len(written)
    resender.stop_now()
    resender.close()
    assert len(written) == n  # nothing is written after close
