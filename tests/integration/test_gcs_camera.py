"""usvdash as a MAVLink camera: a pymavlink ground station picks the boat (TRACK_RECTANGLE/POINT).

The dashboard runs on the simulator (its ground truth scores the boxes) with
``api.gcs_connection`` pointed at the test's ground station, a pymavlink socket on 127.0.0.1.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

import pytest

from usvdash.types import Box

from .conftest import OPERATOR, LiveServer, _serve
from .gcs_station import Station


@pytest.fixture
def station() -> Iterator[Station]:
    s = Station()
    yield s
    s.conn.close()


QGC_POINT_RADIUS = 20 / 1280
"""What QGroundControl sends as TRACK_POINT's radius: its marker's 20 px over the view's width."""


def status_box(msg: Any, width: int, height: int) -> Box:
    return Box.from_normalized(msg.rec_top_x, msg.rec_top_y, msg.rec_bottom_x, msg.rec_bottom_y,
                               width, height)


@pytest.mark.timeout(120)
def test_track_rectangle_point_and_stop_from_a_ground_station(station: Station) -> None:
    gen = _serve(1.0, **{"api.gcs_connection": f"udpout:127.0.0.1:{station.port}",
                         "pipeline.tracker": "csrt", "sim.camera.width_px": 320,
                         "sim.camera.height_px": 240})
    server: LiveServer = next(gen)
    mav = station.mav
    try:
        hb = station.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 100)
        assert hb.type == mav.MAV_TYPE_CAMERA and hb.get_srcSystem() == 1
        assert station.command(mav.MAV_CMD_REQUEST_MESSAGE, 259) == mav.MAV_RESULT_ACCEPTED
        info = station.recv("CAMERA_INFORMATION")
        assert info.flags & mav.CAMERA_CAP_FLAGS_HAS_TRACKING_RECTANGLE
        assert info.flags & mav.CAMERA_CAP_FLAGS_HAS_TRACKING_POINT
        idle = station.recv("CAMERA_TRACKING_IMAGE_STATUS")
        assert idle.tracking_status == 0 and math.isnan(idle.rec_top_x)

        deadline = time.monotonic() + 20
        while server.loop.frame_size() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        width, height = server.loop.frame_size()
        truth = server.loop.truth()
        x, y, w, h = truth["box"]
        result = station.command(mav.MAV_CMD_CAMERA_TRACK_RECTANGLE, x / width, y / height,
                                 (x + w) / width, (y + h) / height)
        assert result == mav.MAV_RESULT_ACCEPTED
        # tracking status with the tracked rectangle on the true box
        ious: list[float] = []
        for _ in range(30):  # the stream flows: each one within recv's 5 s (its rate is not this test's)
            msg = station.recv("CAMERA_TRACKING_IMAGE_STATUS")
            if msg.tracking_status == 1:
                assert msg.tracking_mode == 2 and msg.target_data & 4
                true = Box(*server.loop.truth()["box"])
                ious.append(status_box(msg, width, height).iou(true))
        print(f"tracking status: IoU median {sorted(ious)[len(ious) // 2]:.2f} over 30 messages")
        assert server.app.state.gcs.status_hz >= 10.0  # the rate the camera is set to
        assert ious and sorted(ious)[len(ious) // 2] > 0.5

        # STOP_TRACKING ends them
        assert station.command(mav.MAV_CMD_CAMERA_STOP_TRACKING) == mav.MAV_RESULT_ACCEPTED
        station.recv("CAMERA_TRACKING_IMAGE_STATUS", lambda m: m.tracking_status == 0)
        assert not server.loop.perception.target_selected

        # TRACK_POINT on the boat with QGroundControl's radius (its marker: 20 screen pixels of
        # a 1280 px wide video view): the box is the boat's, reported in rectangle mode
        x, y, w, h = server.loop.truth()["box"]
        result = station.command(mav.MAV_CMD_CAMERA_TRACK_POINT, (x + w / 2) / width,
                                 (y + h / 2) / height, QGC_POINT_RADIUS)
        assert result == mav.MAV_RESULT_ACCEPTED
        msg = station.recv("CAMERA_TRACKING_IMAGE_STATUS", lambda m: m.tracking_status == 1)
        assert msg.tracking_mode == 2 and not math.isnan(msg.rec_top_x)
        box = status_box(msg, width, height)
        true = Box(*server.loop.truth()["box"])
        cx, cy = box.center
        assert true.x - 2 <= cx <= true.x + true.w + 2 and true.y - 2 <= cy <= true.y + true.h + 2
        print(f"TRACK_POINT radius {QGC_POINT_RADIUS:.4f}: IoU {box.iou(true):.2f}")
        assert box.iou(true) >= 0.5, (box, true)

        # a box with a side under 4 px, and values outside 0..1, are refused
        assert station.command(mav.MAV_CMD_CAMERA_TRACK_RECTANGLE, 0.5, 0.5, 0.505, 0.505) \
            == mav.MAV_RESULT_DENIED
        assert station.command(mav.MAV_CMD_CAMERA_TRACK_POINT, 1.5, 0.5, 0.1) == mav.MAV_RESULT_DENIED
        # the page's click does the same through the API
        x, y, w, h = server.loop.truth()["box"]
        with server.client(OPERATOR) as op:
            r = op.post("/api/target/point", json={"x": (x + w / 2) / width, "y": (y + h / 2) / height})
            assert r.status_code == 200, r.text
            assert Box(*r.json()["box"]).iou(Box(x, y, w, h)) > 0.5
            assert op.post("/api/target/point", json={"x": 1.2, "y": 0.5}).status_code == 422
        # another operator holds the lease: the station is refused like the page would be
        server.loop.acquire_lease("someone-else")
        assert station.command(mav.MAV_CMD_CAMERA_TRACK_RECTANGLE, x / width, y / height,
                               (x + w) / width, (y + h) / height) == mav.MAV_RESULT_DENIED
    finally:
        next(gen, None)


def count_status(station: Station, window_s: float) -> int:
    """CAMERA_TRACKING_IMAGE_STATUS messages that arrive within ``window_s``."""
    n, end = 0, time.monotonic() + window_s
    while time.monotonic() < end:
        if station.conn.recv_match(type="CAMERA_TRACKING_IMAGE_STATUS", blocking=True,
                                   timeout=0.05) is not None:
            n += 1
    return n


@pytest.mark.timeout(120)
def test_status_interval_and_the_messages_qgroundcontrol_asks_for(station: Station) -> None:
    """SET_MESSAGE_INTERVAL(275) honoured (-1 off, 0 default, 2 Hz); 260/261/262 answered."""
    gen = _serve(1.0, **{"api.gcs_connection": f"udpout:127.0.0.1:{station.port}",
                         "sim.camera.width_px": 320, "sim.camera.height_px": 240})
    server: LiveServer = next(gen)
    mav = station.mav
    try:
        station.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 100)
        # what QGroundControl asks after CAMERA_INFORMATION, by REQUEST_MESSAGE and the older
        # commands it alternates with on a retry: answered, so it stops asking
        replies: dict[str, Any] = {}
        for msg_id, legacy, kind in ((260, mav.MAV_CMD_REQUEST_CAMERA_SETTINGS, "CAMERA_SETTINGS"),
                                     (261, mav.MAV_CMD_REQUEST_STORAGE_INFORMATION,
                                      "STORAGE_INFORMATION"),
                                     (262, mav.MAV_CMD_REQUEST_CAMERA_CAPTURE_STATUS,
                                      "CAMERA_CAPTURE_STATUS")):
            assert station.command(mav.MAV_CMD_REQUEST_MESSAGE, msg_id) == mav.MAV_RESULT_ACCEPTED
            station.recv(kind)
            assert station.command(legacy, 1) == mav.MAV_RESULT_ACCEPTED
            replies[kind] = station.recv(kind)
        assert replies["CAMERA_SETTINGS"].mode_id == mav.CAMERA_MODE_VIDEO
        assert replies["STORAGE_INFORMATION"].status == mav.STORAGE_STATUS_NOT_SUPPORTED
        capture = replies["CAMERA_CAPTURE_STATUS"]
        assert capture.video_status == 0 and capture.image_status == 0
        # VIDEO_STREAM_INFORMATION exactly when a stream runs (api.video.rtp "auto": on with a
        # ground station when PyAV is installed); the advert itself: test_gcs_video.py
        streaming = server.app.state.video_rtp is not None
        assert station.command(mav.MAV_CMD_REQUEST_MESSAGE, 269) == (
            mav.MAV_RESULT_ACCEPTED if streaming else mav.MAV_RESULT_UNSUPPORTED)

        # off: after the acknowledgement nothing more in 1.5 s (one may be on the wire)
        assert station.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, -1) == mav.MAV_RESULT_ACCEPTED
        count_status(station, 0.3)
        assert count_status(station, 1.5) == 0
        # QGroundControl's 0.5 s: 2 Hz, so 2-4 in 1.5 s (one either side of the window)
        assert station.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, 500000) \
            == mav.MAV_RESULT_ACCEPTED
        count_status(station, 0.3)
        slow = count_status(station, 1.5)
        # 0: the default again (10 Hz): clearly more than at 2 Hz
        assert station.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, 0) == mav.MAV_RESULT_ACCEPTED
        count_status(station, 0.3)
        default = count_status(station, 1.5)
        print(f"status in 1.5 s: {slow} at 2 Hz, {default} at the 10 Hz default")
        assert 2 <= slow <= 4 and default >= 2 * slow
        # faster than the camera sends, and garbage, are refused
        assert station.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, 1000) == mav.MAV_RESULT_DENIED
        assert station.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, -5) == mav.MAV_RESULT_DENIED
    finally:
        next(gen, None)
