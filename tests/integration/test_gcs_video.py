"""The camera component advertises its H.264 stream the way QGroundControl looks for it, and the
stream it advertises plays in QGroundControl's GStreamer pipeline with the tracker's pixels.

QGroundControl (VehicleCameraControl) asks for VIDEO_STREAM_INFORMATION only when CAMERA_INFORMATION
has CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM (256); it asks with MAV_CMD_REQUEST_MESSAGE(269, stream 0 =
all) and, every other retry, the older MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION(0); then the
status the same two ways (270 / MAV_CMD_REQUEST_VIDEO_STREAM_STATUS) for the stream it plays. For
an RTP/UDP stream it opens the URI as given when it has the "udp://" scheme.
"""

from __future__ import annotations

import collections
import time

import cv2
import numpy as np
import pytest

from usvdash.video.frame import FRAME_TOPIC, TrackerFrame

from .conftest import _serve
from .gcs_station import Station
from .gst_receiver import GstH264Receiver, free_udp_port, missing

pytest.importorskip("av", reason="PyAV (usvdash[video]) is not installed")
WHY_NOT = missing()
W, H = 320, 240


@pytest.mark.skipif(WHY_NOT is not None, reason=WHY_NOT or "")
@pytest.mark.timeout(120)
def test_qgroundcontrol_finds_and_plays_the_stream() -> None:
    station, video_port = Station(), free_udp_port()
    receiver = GstH264Receiver(video_port, W, H, keep_every=10)
    gen = _serve(1.0, **{"api.gcs_connection": f"udpout:127.0.0.1:{station.port}",
                         "api.video.rtp": f"127.0.0.1:{video_port}", "pipeline.tracker": "csrt",
                         "sim.camera.width_px": W, "sim.camera.height_px": H})
    server = next(gen)
    mav = station.mav
    shown: collections.deque[np.ndarray] = collections.deque(maxlen=90)  # the tracker's last 3 s
    loop = server.app.state.loop

    @loop.bus.on(FRAME_TOPIC)
    def keep(frame: TrackerFrame) -> None:
        shown.append(frame.image_bgr)

    try:
        station.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 100)
        deadline = time.monotonic() + 30
        while receiver.count < 30 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert receiver.count >= 30, f"{receiver.count} frames decoded in 30 s: {receiver.errors()}"

        result, info = station.ask(mav.MAV_CMD_REQUEST_MESSAGE, 259, reply="CAMERA_INFORMATION")
        assert result == mav.MAV_RESULT_ACCEPTED
        assert info.flags & mav.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
        assert info.flags & mav.CAMERA_CAP_FLAGS_HAS_TRACKING_RECTANGLE
        streams = [station.ask(mav.MAV_CMD_REQUEST_MESSAGE, 269, 0, reply="VIDEO_STREAM_INFORMATION"),
                   station.ask(mav.MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION, 0,
                               reply="VIDEO_STREAM_INFORMATION")]
        for result, s in streams:
            assert result == mav.MAV_RESULT_ACCEPTED
            assert (s.stream_id, s.count, s.type) == (1, 1, mav.VIDEO_STREAM_TYPE_RTPUDP)
            assert s.flags & mav.VIDEO_STREAM_STATUS_FLAGS_RUNNING
            assert (s.resolution_h, s.resolution_v) == (W, H)
            assert s.hfov == round(server.app.state.settings.sim.camera.hfov_deg)
            assert s.uri == f"udp://0.0.0.0:{video_port}"
            assert s.encoding == mav.VIDEO_STREAM_ENCODING_H264
            assert s.framerate > 0 and s.bitrate > 0
        for command, params in ((mav.MAV_CMD_REQUEST_MESSAGE, (270, 1)),
                                (mav.MAV_CMD_REQUEST_VIDEO_STREAM_STATUS, (1,))):
            result, status = station.ask(command, *params, reply="VIDEO_STREAM_STATUS")
            assert result == mav.MAV_RESULT_ACCEPTED
            assert status.stream_id == 1 and status.flags & mav.VIDEO_STREAM_STATUS_FLAGS_RUNNING
            assert (status.resolution_h, status.resolution_v) == (W, H)
        assert station.ask(mav.MAV_CMD_REQUEST_MESSAGE, 269, 2)[0] == mav.MAV_RESULT_DENIED  # no stream 2

        # the advertised port is where the frames come, and they are the tracker's frames
        frames_before = receiver.count
        time.sleep(1.0)
        assert receiver.count > frames_before
        recent = list(shown)
        decoded = receiver.kept[-1]
        assert decoded.shape == (H, W, 3)
        psnr_db = max(float(cv2.PSNR(decoded, s)) for s in recent)
        print(f"decoded {receiver.count} frames; newest kept frame: {psnr_db:.1f} dB to the tracker's")
        assert psnr_db >= 30.0
    finally:
        loop.bus.remove_callback(FRAME_TOPIC, keep)
        try:
            next(gen, None)
        finally:
            receiver.stop()
            station.conn.close()


@pytest.mark.timeout(120)
def test_no_stream_no_flag_and_unsupported() -> None:
    station = Station()
    gen = _serve(1.0, **{"api.gcs_connection": f"udpout:127.0.0.1:{station.port}",
                         "api.video.rtp": "off", "pipeline.tracker": "csrt",
                         "sim.camera.width_px": W, "sim.camera.height_px": H})
    server = next(gen)
    mav = station.mav
    try:
        assert server.app.state.video_rtp is None
        station.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 100)
        result, info = station.ask(mav.MAV_CMD_REQUEST_MESSAGE, 259, reply="CAMERA_INFORMATION")
        assert not info.flags & mav.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
        assert station.ask(mav.MAV_CMD_REQUEST_MESSAGE, 269, 0)[0] == mav.MAV_RESULT_UNSUPPORTED
        assert station.ask(mav.MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION, 0)[0] == mav.MAV_RESULT_UNSUPPORTED
    finally:
        next(gen, None)
        station.conn.close()
