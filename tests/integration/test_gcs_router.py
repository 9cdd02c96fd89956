"""QGroundControl finds usvdash's camera through the MAVLink router, beside the autopilot.

The layout of docs/hardware.md ("A MAVLink router on the companion"), all on 127.0.0.1: a
``MavlinkRouter`` between the autopilot (a pymavlink peer here; ArduPilot Rover SITL in the
``sitl`` test), the ground station (``qgc.QgcEmulator``, which follows QGroundControl's rules; or
MAVSDK-Python) and usvdash's camera (``api.gcs_connection`` on a router endpoint, system id 1 like
the autopilot). The dashboard runs on the simulator, whose ground truth scores the boxes.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import pytest

from usvdash.mavlink.link import mavutil
from usvdash.mavlink.router import MavlinkRouter
from usvdash.types import Box

from .conftest import LiveServer, _serve
from .gst_receiver import free_udp_port
from .qgc import QgcEmulator
from .sitl import Sitl, sitl_dir

SIZE = {"sim.camera.width_px": 320, "sim.camera.height_px": 240}


class PeerAutopilot:
    """System 1, component 1: heartbeats (once ``start()``) and an ACCEPTED for every command to it."""

    def __init__(self) -> None:
        mu = mavutil()
        self.mav = mu.mavlink
        self.conn: Any = mu.mavlink_connection("udpin:127.0.0.1:0", source_system=1,
                                               source_component=1, dialect="ardupilotmega")
        self.commands: list[int] = []
        self.heard: set[tuple[int, int]] = set()
        self._beat = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return int(self.conn.port.getsockname()[1])

    def start(self) -> None:
        self._beat.set()

    def _run(self) -> None:
        last = 0.0
        while not self._stop.is_set():
            if self._beat.is_set() and time.monotonic() - last >= 1.0:
                last = time.monotonic()
                self.conn.mav.heartbeat_send(self.mav.MAV_TYPE_SURFACE_BOAT,
                                             self.mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                             self.mav.MAV_STATE_STANDBY)
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.heard.add((msg.get_srcSystem(), msg.get_srcComponent()))
            if msg.get_type() == "COMMAND_LONG" and msg.target_component == 1:
                self.commands.append(int(msg.command))
                self.conn.mav.command_ack_send(msg.command, 0, 0, 0, msg.get_srcSystem(),
                                               msg.get_srcComponent())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()


def wait_frame(server: LiveServer) -> tuple[int, int]:
    deadline = time.monotonic() + 20
    while server.loop.frame_size() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    size = server.loop.frame_size()
    assert size is not None, "no camera frame within 20 s"
    return size


def point_pick_iou(qgc: QgcEmulator, server: LiveServer) -> float:
    """TRACK_POINT on the boat's centre with QGroundControl's radius: the status box's IoU."""
    width, height = wait_frame(server)
    x, y, w, h = server.loop.truth()["box"]
    assert qgc.track_point((x + w / 2) / width, (y + h / 2) / height) == 0
    status = qgc.recv(lambda m: m.get_type() == "CAMERA_TRACKING_IMAGE_STATUS"
                      and m.tracking_status == 1, 5.0)
    assert status is not None, "no active tracking status within 5 s"
    assert status.tracking_mode == 2 and not math.isnan(status.rec_top_x)
    box = Box.from_normalized(status.rec_top_x, status.rec_top_y, status.rec_bottom_x,
                              status.rec_bottom_y, width, height)
    return box.iou(Box(*server.loop.truth()["box"]))


def check_stream_advert(qgc: QgcEmulator, got: dict[str, Any], server: LiveServer) -> None:
    """The stream is advertised (flag 256, VIDEO_STREAM_INFORMATION answered) exactly when one runs."""
    streaming = getattr(server.app.state, "video_rtp", None) is not None
    advertised = bool(got["CAMERA_INFORMATION"].flags & qgc.mav.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM)
    assert advertised == streaming
    if streaming:
        stream = got["VIDEO_STREAM_INFORMATION"]
        assert stream is not None and stream.uri, "flag 256 set but no VIDEO_STREAM_INFORMATION"
        print(f"video stream advertised: {stream.uri}")


def status_after_stop(qgc: QgcEmulator) -> int:
    """STOP_TRACKING and SET_MESSAGE_INTERVAL(275, -1), as QGroundControl: status in 1.5 s after."""
    assert qgc.stop_tracking() == 0
    qgc.recv(lambda m: False, 0.3)  # what was already on the wire
    return sum(1 for _ in iter(lambda: qgc.recv(
        lambda m: m.get_type() == "CAMERA_TRACKING_IMAGE_STATUS", 1.5), None))


@pytest.mark.timeout(120)
def test_qgroundcontrol_finds_the_camera_only_beside_an_autopilot() -> None:
    ap, qgc, cam_port = PeerAutopilot(), QgcEmulator(), free_udp_port()
    router = MavlinkRouter([f"udpout:127.0.0.1:{ap.port}", f"udpout:127.0.0.1:{qgc.port}",
                            f"udpin:127.0.0.1:{cam_port}"])
    gen = _serve(1.0, **{"api.gcs_connection": f"udpout:127.0.0.1:{cam_port}",
                         "pipeline.tracker": "csrt", **SIZE})
    server = next(gen)
    try:
        # the camera alone: its heartbeats arrive, but no vehicle, so no camera
        hb = qgc.recv(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 100, 5.0)
        assert hb is not None and hb.get_srcSystem() == 1
        qgc.recv(lambda m: False, 2.5)
        assert qgc.vehicle is None and qgc.camera is None
        # the autopilot's heartbeat through the same router: the vehicle, then its camera
        ap.start()
        assert qgc.discover() == (1, 100)
        got = qgc.camera_sequence()
        info = got["CAMERA_INFORMATION"]
        assert info is not None and info.flags & qgc.mav.CAMERA_CAP_FLAGS_HAS_TRACKING_POINT
        assert info.flags & qgc.mav.CAMERA_CAP_FLAGS_HAS_TRACKING_RECTANGLE
        assert all(got[kind] is not None for kind in
                   ("CAMERA_SETTINGS", "CAMERA_CAPTURE_STATUS", "STORAGE_INFORMATION")), got
        check_stream_advert(qgc, got, server)
        # commands for the autopilot reach it, and the camera leaves them alone
        assert qgc.command((1, 1), qgc.mav.MAV_CMD_REQUEST_MESSAGE, 148) == 0
        assert 512 in ap.commands and (1, 100) in ap.heard

        iou = point_pick_iou(qgc, server)
        print(f"TRACK_POINT through the router (radius 20/1280): IoU {iou:.2f}")
        assert iou >= 0.5
        assert status_after_stop(qgc) == 0
        assert qgc.refusals == [], qgc.refusals
        print("router frames in:", [e.received for e in router.endpoints],
              "dropped:", [e.dropped for e in router.endpoints])
    finally:
        next(gen, None)
        router.close()
        ap.close()
        qgc.close()


@pytest.fixture
def mavsdk_module() -> Any:
    try:
        import mavsdk
        from mavsdk.plugins.camera import Camera
    except (ImportError, OSError) as exc:  # the wheel ships a C library: it may not load
        pytest.skip(f"MAVSDK-Python cannot run here ({exc}): pip install mavsdk")
    return mavsdk, Camera


@pytest.mark.timeout(120)
def test_mavsdk_discovers_the_camera_and_tracks(mavsdk_module: Any) -> None:
    mavsdk, camera_cls = mavsdk_module
    ap, gcs_port, cam_port = PeerAutopilot(), free_udp_port(), free_udp_port()
    ap.start()
    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(
        mavsdk.ComponentType.GROUND_STATION))
    assert sdk.add_any_connection(f"udpin://127.0.0.1:{gcs_port}") == mavsdk.ConnectionResult.SUCCESS
    router = MavlinkRouter([f"udpout:127.0.0.1:{ap.port}", f"udpout:127.0.0.1:{gcs_port}",
                            f"udpin:127.0.0.1:{cam_port}"])
    gen = _serve(1.0, **{"api.gcs_connection": f"udpout:127.0.0.1:{cam_port}", **SIZE})
    server = next(gen)
    camera = None
    try:
        system = sdk.first_autopilot(15.0)
        assert system is not None, "MAVSDK saw no autopilot through the router"
        deadline = time.monotonic() + 15
        while not system.has_camera() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert system.has_camera(), f"no camera; components {system.component_ids()}"
        camera = camera_cls(system)
        cameras: list[Any] = []
        while not cameras and time.monotonic() < deadline:
            cameras = list(camera.camera_list().cameras)
            time.sleep(0.1)
        assert cameras, "MAVSDK listed no camera (CAMERA_INFORMATION not taken)"
        assert cameras[0].component_id == 100 and cameras[0].vendor_name == "usvdash"
        width, height = wait_frame(server)
        x, y, w, h = server.loop.truth()["box"]
        camera.track_rectangle(100, x / width, y / height, (x + w) / width, (y + h) / height)
        assert server.loop.perception.target_selected
        camera.track_stop(100)
        assert not server.loop.perception.target_selected
    finally:
        if camera is not None:
            camera.destroy()
        sdk.destroy()
        next(gen, None)
        router.close()
        ap.close()


@pytest.mark.sitl
@pytest.mark.timeout(240)
def test_qgroundcontrol_through_the_router_with_ardupilot_sitl(
        tmp_path_factory: pytest.TempPathFactory) -> None:
    """The router on SITL's SERIAL0: Rover's heartbeat makes the vehicle, the camera joins it."""
    sitl = Sitl(sitl_dir(), tmp_path_factory.mktemp("sitl-router"))
    try:
        sitl.start()
        qgc, cam_port = QgcEmulator(), free_udp_port()
        router = MavlinkRouter(["tcp:127.0.0.1:5760", f"udpout:127.0.0.1:{qgc.port}",
                                f"udpin:127.0.0.1:{cam_port}"])
        gen = _serve(1.0, **{"api.gcs_connection": f"udpout:127.0.0.1:{cam_port}",
                             "pipeline.tracker": "csrt", **SIZE})
        server = next(gen)
        try:
            assert qgc.discover(30.0) == (1, 100)
            hb = qgc.recv(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1, 5)
            assert hb is not None and hb.autopilot == qgc.mav.MAV_AUTOPILOT_ARDUPILOTMEGA
            # Rover answers the station through the router; its streams reach it
            assert qgc.command((1, 1), qgc.mav.MAV_CMD_REQUEST_MESSAGE, 148, timeout_s=3) == 0
            assert qgc.recv(lambda m: m.get_type() == "AUTOPILOT_VERSION", 3) is not None
            assert qgc.recv(lambda m: m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1, 5)
            got = qgc.camera_sequence()
            assert all(v is not None for v in got.values()), got
            check_stream_advert(qgc, got, server)
            iou = point_pick_iou(qgc, server)
            print(f"SITL + router: TRACK_POINT IoU {iou:.2f}")
            assert iou >= 0.5
            assert status_after_stop(qgc) == 0
            assert qgc.refusals == [], qgc.refusals
        finally:
            next(gen, None)
            router.close()
            qgc.close()
    finally:
        sitl.close()

