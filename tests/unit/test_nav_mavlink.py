"""The ``mavlink`` navigation source against a pymavlink peer on 127.0.0.1."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from usvdash.errors import ConfigError
from usvdash.mavlink import frames
from usvdash.pipeline.nav import make_nav
from usvdash.pipeline.nav.mavlink import MavlinkNav
from usvdash.types import NavState

from .mavlink_peer import Peer


@pytest.fixture
def peer() -> Iterator[Peer]:
    p = Peer()
    yield p
    p.close()


def test_asks_for_each_stream_and_converts_every_message(peer: Peer) -> None:
    nav = make_nav("mavlink", connection=peer.url)
    assert isinstance(nav, MavlinkNav)
    try:
        peer.wait_known()
        deadline = time.monotonic() + 5
        while len(nav.streams_acknowledged) < 7 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert nav.streams_acknowledged == {"ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                                            "VFR_HUD", "DISTANCE_SENSOR", "OBSTACLE_DISTANCE",
                                            "HEARTBEAT"}
        mav = peer.mavlink
        asks = {int(m.param1): m.param2 for m in peer.messages("COMMAND_LONG")
                if m.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL}
        assert asks[mav.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(1e6 / 50)  # microseconds

        before = nav.read(0.0)
        assert before.fault is not None and "no ATTITUDE from the autopilot yet" in before.fault
        assert not before.healthy and before.age_s("attitude") is None

        # heading north (yaw 0), turning to starboard, port-up roll, nose-up pitch
        peer.send("attitude", 0, 0.1, 0.05, 0.0, 0.0, 0.0, 0.2)
        peer.send("local_position_ned", 0, 10.0, 5.0, 0.0, 1.5, 0.2, 0.0)  # 10 m N, 5 m E; going N
        peer.send("vfr_hud", 1.5, 1.51, 0, 30, 0.0, 0.0)
        peer.send("distance_sensor", 0, 20, 3000, 850, 0, 0, 0, 0)  # forward: 8.5 m
        peer.send("distance_sensor", 0, 20, 3000, 200, 0, 1, 4, 0)  # rear-facing: ignored
        sectors = [65535] * 72
        sectors[6] = 1234  # 6 x 5 deg = 30 deg clockwise of the bow (starboard)
        peer.send("obstacle_distance", 0, 0, sectors, 5, 20, 3000, 5.0, 0.0, mav.MAV_FRAME_BODY_FRD)
        peer.send("heartbeat", mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 128 | 1,
                  15, mav.MAV_STATE_ACTIVE)
        deadline = time.monotonic() + 3
        state = nav.read(1.0)
        while time.monotonic() < deadline and (state.range_m is None or not state.obstacles
                                               or nav.autopilot is None or state.fault):
            time.sleep(0.01)
            state = nav.read(1.0)
        assert state.fault is None and state.healthy
        assert state.t_s == 1.0
        assert state.psi_rad == pytest.approx(math.pi / 2)  # north
        assert state.r_rad_s == pytest.approx(-0.2)  # starboard turn: negative here
        assert state.roll_rad == pytest.approx(0.1) and state.pitch_rad == pytest.approx(-0.05)
        assert state.x_m == pytest.approx(5.0) and state.y_m == pytest.approx(10.0)  # east, north
        assert state.u_m_s == pytest.approx(1.5)  # moving along the heading
        assert state.sog_m_s == pytest.approx(1.51)
        assert state.range_m == pytest.approx(8.5) and state.range_bearing_rad == 0.0
        assert len(state.obstacles) == 1
        assert state.obstacles[0] == pytest.approx((12.34, -math.radians(30.0)))
        assert {g for g, _ in state.ages_s} == {"attitude", "position", "speed", "range", "scan"}
        scan = state.scan  # the same sectors as a body-frame sweep, > 0 left
        assert scan is not None and scan.n_beams == 72 and state.age_s("scan") is not None
        assert math.degrees(scan.angles_rad()[0]) == pytest.approx(-180.0)
        assert math.degrees(scan.angle_step_rad) == pytest.approx(5.0)
        (hit,) = np.nonzero(scan.valid())
        assert math.degrees(scan.angles_rad()[hit[0]]) == pytest.approx(-30.0)
        assert scan.ranges_m[hit[0]] == pytest.approx(12.34)
        assert (scan.range_min_m, scan.range_max_m) == (0.2, 30.0)
        assert scan.t_s <= 1.0
        assert nav.autopilot is not None
        assert (nav.autopilot.mode, nav.autopilot.armed) == ("GUIDED", True)

        # ages grow while nothing comes; past stale_after_s the source reports a fault
        a1 = state.age_s("attitude")
        time.sleep(0.4)
        later = nav.read(2.0)
        assert later.age_s("attitude") is not None and a1 is not None
        assert later.age_s("attitude") > a1 + 0.3  # type: ignore[operator]
        assert later.fault is not None and "no ATTITUDE for" in later.fault
        assert not later.healthy
        assert later.range_m is not None  # range_stale_s is 0.5 s: still there
        time.sleep(0.2)
        assert nav.read(2.5).range_m is None  # an old range return is dropped
        # fresh attitude and velocity again: healthy again
        peer.send("attitude", 0, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0)  # east
        peer.send("local_position_ned", 0, 10.0, 5.0, 0.0, 0.0, 1.0, 0.0)  # going east
        deadline = time.monotonic() + 2
        while time.monotonic() < deadline and nav.read(3.0).fault is not None:
            time.sleep(0.01)
        again = nav.read(3.0)
        assert again.fault is None and again.psi_rad == pytest.approx(0.0, abs=1e-6)
        assert again.u_m_s == pytest.approx(1.0)
    finally:
        nav.close()
        nav.close()


def read_until(nav: MavlinkNav, check: Callable[[NavState], bool], timeout_s: float = 2.0) -> NavState:
    deadline = time.monotonic() + timeout_s
    state = nav.read(0.0)
    while time.monotonic() < deadline and not check(state):
        time.sleep(0.01)
        state = nav.read(0.0)
    return state


def test_global_position_from_the_ekf_origin_never_from_a_zero_fix(peer: Peer) -> None:
    """Before a fix an autopilot sends lat = lon = 0: no position, not a 5,700 km one; the local
    frame is the EKF origin's (GPS_GLOBAL_ORIGIN), not the first fix's."""
    nav = MavlinkNav(peer.url, heartbeat_timeout_s=0.3)
    try:
        peer.wait_known()
        mav = peer.mavlink
        peer.send("heartbeat", mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 4,
                  mav.MAV_STATE_ACTIVE)
        peer.send("global_position_int", 0, 0, 0, 0, 0, 0, 0, 0, 0)  # no fix yet
        peer.send("attitude", 0, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0)  # heading east
        assert read_until(nav, lambda s: s.age_s("attitude") is not None).x_m is None
        lat0, lon0 = 47.0, 8.0
        north = math.degrees(10 / 6378137.0)
        # a first fix 10 m north of the origin: without the origin, still no position
        peer.send("global_position_int", 0, int((lat0 + north) * 1e7), int(lon0 * 1e7), 0, 0, 0, 200, 0, 9000)
        time.sleep(0.2)
        assert nav.read(0.0).x_m is None
        assert peer.wait_message("COMMAND_LONG", lambda m: m.command == mav.MAV_CMD_REQUEST_MESSAGE
                                 and int(m.param1) == 49)  # it asks for the origin
        peer.send("gps_global_origin", int(lat0 * 1e7), int(lon0 * 1e7), 0, 0)
        peer.send("global_position_int", 0, int((lat0 + north) * 1e7), int(lon0 * 1e7), 0, 0, 0, 200, 0, 9000)
        state = read_until(nav, lambda s: s.y_m is not None)
        assert state.x_m == pytest.approx(0.0, abs=0.02) and state.y_m == pytest.approx(10.0, abs=0.02)
        assert state.u_m_s == pytest.approx(2.0)  # 2 m/s east, heading east
        assert nav.origin.source == "GPS_GLOBAL_ORIGIN"
        assert nav.autopilot is not None and nav.autopilot.mode == "HOLD" and not nav.autopilot.armed
        time.sleep(0.4)
        stale = nav.read(1.0)
        assert stale.fault is not None and "no autopilot heartbeat for" in stale.fault
    finally:
        nav.close()


def test_origin_from_home_position_and_no_jump_when_local_position_stops(peer: Peer) -> None:
    """HOME_POSITION gives the origin too (home's lat/lon minus its local x, y); the fallback
    from LOCAL_POSITION_NED to GLOBAL_POSITION_INT then lands on the same spot."""
    nav = MavlinkNav(peer.url)
    try:
        peer.wait_known()
        lat0, lon0 = 51.5, -0.1
        home = frames.local_enu_to_latlon(3.0, -4.0, lat0, lon0)  # home 3 m east, 4 m south
        peer.send("home_position", int(round(home[0] * 1e7)), int(round(home[1] * 1e7)), 0, -4.0, 3.0, 0.0,
                  [1, 0, 0, 0], 0, 0, 0, 0)
        boat = frames.local_enu_to_latlon(20.0, 30.0, lat0, lon0)  # 20 m east, 30 m north
        peer.send("attitude", 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        peer.send("local_position_ned", 0, 30.0, 20.0, 0.0, 0.0, 0.0, 0.0)
        peer.send("global_position_int", 0, int(round(boat[0] * 1e7)), int(round(boat[1] * 1e7)), 0, 0, 0, 0, 0, 0)
        local = read_until(nav, lambda s: s.x_m is not None and nav.origin.latlon_deg is not None)
        assert (local.x_m, local.y_m) == pytest.approx((20.0, 30.0))
        assert nav.origin.source == "HOME_POSITION"
        time.sleep(nav.stale_limit_s("LOCAL_POSITION_NED") + 0.1)  # the local stream stops
        peer.send("global_position_int", 0, int(round(boat[0] * 1e7)), int(round(boat[1] * 1e7)), 0, 0, 0, 0, 0, 0)
        glob = read_until(nav, lambda s: s.x_m is not None)
        assert glob.x_m is not None and glob.y_m is not None
        assert math.hypot(glob.x_m - 20.0, glob.y_m - 30.0) < 0.05
    finally:
        nav.close()


def test_stale_limits_follow_the_received_rate(peer: Peer) -> None:
    """A stream that arrives at 5 Hz is stale after 3 of its periods (0.6 s), not after 0.3 s;
    attitude slower than min_rate_hz (3 Hz here) is a fault that says what to change."""
    nav = MavlinkNav(peer.url, min_rate_hz=3.0)
    try:
        peer.wait_known()
        assert nav.stale_limit_s("ATTITUDE") == pytest.approx(0.3)  # nothing received: the floor
        for i in range(8):
            peer.send("attitude", i * 200, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            peer.send("local_position_ned", i * 200, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            time.sleep(0.2)
        assert nav.stale_limit_s("ATTITUDE") == pytest.approx(0.6, abs=0.08)
        state = nav.read(0.0)
        assert state.fault is None, state.fault  # 0.2 s old at 5 Hz: fresh
        for i in range(8):  # 2.5 Hz for 3 s: the whole window
            peer.send("attitude", 2000 + i * 400, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            peer.send("local_position_ned", 2000 + i * 400, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            time.sleep(0.4)
        slow = nav.read(0.0).fault
        assert slow is not None and "ATTITUDE arrives at" in slow and "SCHED_LOOP_RATE" in slow
    finally:
        nav.close()


def test_obstacle_distance_becomes_a_laser_scan(peer: Peer) -> None:
    """Sectors clockwise from the stern (-180 deg, the fake autopilot's layout) with "no
    information", "nothing there" (max + 1) and out-of-range values among real returns."""
    nav = MavlinkNav(peer.url)
    try:
        peer.wait_known()
        mav = peer.mavlink
        sectors = [65535] * 72
        sectors[36] = 500  # -180 + 36 x 5 = 0 deg: dead ahead
        sectors[27] = 800  # -45 deg FRD: 45 deg to port
        sectors[45] = 3001  # max_distance + 1: nothing there
        sectors[40] = 10  # under min_distance
        peer.send("obstacle_distance", 0, 0, sectors, 5, 20, 3000, 5.0, -180.0, mav.MAV_FRAME_BODY_FRD)
        deadline = time.monotonic() + 3
        state = nav.read(5.0)
        while time.monotonic() < deadline and state.scan is None:
            time.sleep(0.01)
            state = nav.read(5.0)
        scan = state.scan
        assert scan is not None and scan.n_beams == 72
        angles = np.degrees(scan.angles_rad()[scan.valid()])
        assert angles == pytest.approx([0.0, 45.0])
        assert scan.ranges_m[scan.valid()] == pytest.approx([5.0, 8.0])
        assert int(np.isnan(scan.ranges_m).sum()) == 70
        pts = scan.points_body()
        assert pts[1] == pytest.approx([8.0 * math.cos(math.pi / 4), 8.0 * math.sin(math.pi / 4)])  # left: y > 0
    finally:
        nav.close()


def test_parameters_are_checked() -> None:
    with pytest.raises(ConfigError, match="nav mavlink.stale_after_s must be > 0, got -1"):
        MavlinkNav("udpout:127.0.0.1:9", stale_after_s=-1)
    with pytest.raises(ConfigError, match="unknown message 'GPS_RAW'; choose from: ATTITUDE"):
        MavlinkNav("udpout:127.0.0.1:9", rates_hz={"GPS_RAW": 5.0})
