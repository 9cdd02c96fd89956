"""usvdash as a MAVLink camera: QGroundControl picks the target in its own video view.

With ``usvdash serve --gcs <connection>`` (``api.gcs_connection``) usvdash speaks MAVLink as a
camera component (``MAV_COMP_ID_CAMERA`` = 100 on the boat's system id, REFERENCE.md 6).
QGroundControl only talks to a camera of a vehicle it knows (a heartbeat from component 1 of the
same system, on the same link): on a boat the connection goes through a MAVLink router that also
carries the autopilot (``usvdash.mavlink.router``, docs/hardware.md).

- ``HEARTBEAT`` at 1 Hz (``MAV_TYPE_CAMERA``); ``CAMERA_INFORMATION`` with
  ``CAMERA_CAP_FLAGS_HAS_TRACKING_POINT | ..._RECTANGLE`` at start and when asked; what
  QGroundControl asks next is answered too, so it stops asking: ``CAMERA_SETTINGS`` (video mode),
  ``STORAGE_INFORMATION`` (no storage) and ``CAMERA_CAPTURE_STATUS`` (idle), each by
  ``MAV_CMD_REQUEST_MESSAGE`` or the older per-message command;
- with a video stream (``video``: the H.264/RTP stream of ``usvdash.video``),
  ``CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM`` in ``CAMERA_INFORMATION``, and ``VIDEO_STREAM_INFORMATION`` /
  ``VIDEO_STREAM_STATUS`` (stream 1, or 0 = all) by ``MAV_CMD_REQUEST_MESSAGE`` 269 / 270 or the older
  ``MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION`` / ``_STATUS``: QGroundControl plays that stream and
  draws its tracking rectangle on it. Without one both are UNSUPPORTED;
- ``MAV_CMD_CAMERA_TRACK_RECTANGLE`` (2005: top-left x, y, bottom-right x, y, normalised 0..1),
  ``MAV_CMD_CAMERA_TRACK_POINT`` (2004: x, y, radius, normalised) and
  ``MAV_CMD_CAMERA_STOP_TRACKING`` (2010), each answered by ``COMMAND_ACK``: ACCEPTED, DENIED
  (another operator holds the lease, a box side under 4 px, values outside 0..1),
  TEMPORARILY_REJECTED (no frame yet). A point becomes a box by the proposal around the pixel
  (``usvdash.pipeline.proposal``) searched over at least ``POINT_SEARCH_MIN`` of the width:
  QGroundControl's radius is its marker's 20 screen pixels, not the target's size;
- ``CAMERA_TRACKING_IMAGE_STATUS`` (275) at ``api.gcs_status_hz`` until the station sets its
  interval with ``MAV_CMD_SET_MESSAGE_INTERVAL`` (QGroundControl: 0.5 s on tracking, -1 = off
  on stop; 0 = back to the default; faster than ``MAX_STATUS_HZ`` DENIED). Whenever a box is
  tracked it is reported in rectangle mode (2) with ``rec_*``, a point pick included
  (QGroundControl draws point mode as a square around the point); NaN and ``idle`` otherwise.

The station is one more operator client (``client_id`` "gcs"): the lease and the supervisor's
rules apply to it as to the page (``LiveLoop.select_target`` / ``clear_target``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from typing import Any, Protocol

from usvdash.control.supervisor import SupervisorError
from usvdash.mavlink.link import MavlinkLink
from usvdash.operator import LoopUnavailable
from usvdash.types import Box
from usvdash.video.advert import VideoAdvertiser

log = logging.getLogger(__name__)

CLIENT_ID = "gcs"
COMPONENT_ID = 100  # MAV_COMP_ID_CAMERA
MIN_BOX_PX = 4.0  # a side shorter than this is a slip of the mouse, not a target
POINT_SEARCH_MIN = 0.08
"""Smallest search radius of a point pick, a fraction of the width (the page's default)."""
MAX_STATUS_HZ = 50.0
MSG_CAMERA_INFORMATION, MSG_CAMERA_SETTINGS, MSG_STORAGE_INFORMATION = 259, 260, 261
MSG_CAMERA_CAPTURE_STATUS, MSG_TRACKING_STATUS = 262, 275
TRACKING_IDLE, TRACKING_ACTIVE = 0, 1
MODE_NONE, MODE_RECTANGLE = 0, 2
TARGET_IN_STATUS = 4
LEGACY_REQUESTS = {521: MSG_CAMERA_INFORMATION, 522: MSG_CAMERA_SETTINGS,
                   525: MSG_STORAGE_INFORMATION, 527: MSG_CAMERA_CAPTURE_STATUS}
"""The older ``MAV_CMD_REQUEST_*`` commands QGroundControl alternates with REQUEST_MESSAGE."""
MSG_VIDEO_STREAM_INFORMATION, MSG_VIDEO_STREAM_STATUS = 269, 270
LEGACY_STREAM_REQUESTS = {2504: MSG_VIDEO_STREAM_INFORMATION, 2505: MSG_VIDEO_STREAM_STATUS}
"""``MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION`` / ``_STATUS``: param1 is the stream id."""


class TrackingFacade(Protocol):
    """What the camera needs of the operator interface (``usvdash.operator.OperatorInterface``:
    the in-process loop, or the loop process's client, which may raise ``LoopUnavailable``)."""

    def frame_size(self) -> tuple[int, int] | None: ...

    def select_target(self, client_id: str, box: Box) -> None: ...

    def select_point(self, client_id: str, x_px: float, y_px: float, radius_px: float) -> Box: ...

    def clear_target(self, client_id: str) -> None: ...

    def tracked_box(self) -> Box | None: ...


class GcsCamera:
    """The camera component on ``connection`` until ``close()``.

    Args:
        loop: the live loop's operator facade.
        connection: pymavlink connection string towards the ground station
            ("udpout:127.0.0.1:14550": QGroundControl listens on 14550; on a boat, a local
            endpoint of the MAVLink router that also carries the autopilot).
        system_id: the boat's MAVLink system id (the autopilot's ``SYSID_THISMAV``).
        status_hz: tracking-status rate until the station asks for another (at least 10 Hz).
        video: the stream to advertise (``usvdash.video.stream.RtpVideoStream``); None: no stream.
    """

    def __init__(self, loop: TrackingFacade, connection: str, *, system_id: int = 1,
                 status_hz: float = 10.0, video: VideoAdvertiser | None = None) -> None:
        self.loop = loop
        self.video = video
        self.system_id = int(system_id)
        self.default_status_hz = max(10.0, float(status_hz))
        self.status_hz: float | None = self.default_status_hz
        """The tracking-status rate now; None: switched off by the station (interval -1)."""
        self.link = MavlinkLink(connection, source_system=system_id, source_component=COMPONENT_ID,
                                target_system=255, target_component=0, heartbeat_type=30,
                                accept_any=True)
        self._mav = self.link.mavlink
        self._tracking = False
        self._lock = threading.Lock()
        self.status_sent = 0
        self._due: list[int] = []  # messages asked for, sent after their acknowledgement
        self._stop = threading.Event()
        self._rate_changed = threading.Event()
        self.link.add_listener(self._on_message)
        self._send(MSG_CAMERA_INFORMATION)
        self._thread = threading.Thread(target=self._status_loop, name="gcs-camera", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._rate_changed.set()
        self._thread.join(timeout=2.0)
        self.link.close()

    # ------------------------------------------------------------------ commands in
    def _on_message(self, msg: Any) -> None:
        if msg.get_type() != "COMMAND_LONG" or msg.target_component not in (0, COMPONENT_ID) \
                or msg.target_system not in (0, self.system_id):
            return  # through a router the camera sees the autopilot's commands too
        try:
            result = self._command(msg)
        except LoopUnavailable:  # the loop process is gone or stopping: the station may try again
            result = int(self._mav.MAV_RESULT_TEMPORARILY_REJECTED)
        if result is not None:
            self.link.send("command_ack", msg.command, result, 0, 0, msg.get_srcSystem(),
                           msg.get_srcComponent())
        due, self._due = self._due, []
        for msg_id in due:  # the asked-for message follows its acknowledgement
            self._send(msg_id)

    def _command(self, msg: Any) -> int | None:
        mav = self._mav
        cmd = int(msg.command)
        asked = int(msg.param1) if cmd == mav.MAV_CMD_REQUEST_MESSAGE else LEGACY_REQUESTS.get(cmd)
        if asked in (MSG_VIDEO_STREAM_INFORMATION, MSG_VIDEO_STREAM_STATUS) or cmd in LEGACY_STREAM_REQUESTS:
            return self._stream_request(msg)
        if asked in (MSG_CAMERA_INFORMATION, MSG_CAMERA_SETTINGS, MSG_STORAGE_INFORMATION,
                     MSG_CAMERA_CAPTURE_STATUS):
            self._due.append(asked)
            return int(mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL and int(msg.param1) == MSG_TRACKING_STATUS:
            return self._set_status_interval(float(msg.param2))
        if cmd == mav.MAV_CMD_CAMERA_TRACK_RECTANGLE:
            return self._track_rectangle(msg.param1, msg.param2, msg.param3, msg.param4)
        if cmd == mav.MAV_CMD_CAMERA_TRACK_POINT:
            return self._track_point(msg.param1, msg.param2, msg.param3)
        if cmd == mav.MAV_CMD_CAMERA_STOP_TRACKING:
            try:
                self.loop.clear_target(CLIENT_ID)
            except SupervisorError:
                return int(mav.MAV_RESULT_DENIED)
            with self._lock:
                self._tracking = False
            return int(mav.MAV_RESULT_ACCEPTED)
        if msg.target_component == COMPONENT_ID:
            return int(mav.MAV_RESULT_UNSUPPORTED)
        return None  # broadcast commands for someone else

    def _stream_request(self, msg: Any) -> int:
        mav, cmd = self._mav, int(msg.command)
        legacy = LEGACY_STREAM_REQUESTS.get(cmd)
        asked, stream_id = (legacy, msg.param1) if legacy is not None else (int(msg.param1), msg.param2)
        if self.video is None:
            return int(mav.MAV_RESULT_UNSUPPORTED)
        if int(stream_id) not in (0, self.video.advert().stream_id):  # 0: all streams
            return int(mav.MAV_RESULT_DENIED)
        self._due.append(asked)
        return int(mav.MAV_RESULT_ACCEPTED)

    def _set_status_interval(self, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL's rule: -1 off, 0 the default, else every ``interval_us``."""
        mav = self._mav
        if not math.isfinite(interval_us) or interval_us < -1:
            return int(mav.MAV_RESULT_DENIED)
        if interval_us == -1:
            rate: float | None = None
        elif interval_us == 0:
            rate = self.default_status_hz
        else:
            rate = 1e6 / interval_us
            if rate > MAX_STATUS_HZ:
                return int(mav.MAV_RESULT_DENIED)
        self.status_hz = rate
        self._rate_changed.set()
        return int(mav.MAV_RESULT_ACCEPTED)

    def _track_rectangle(self, x0: float, y0: float, x1: float, y1: float) -> int:
        mav = self._mav
        size = self.loop.frame_size()
        if size is None:
            return int(mav.MAV_RESULT_TEMPORARILY_REJECTED)
        if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in (x0, y0, x1, y1)):
            return int(mav.MAV_RESULT_DENIED)
        box = Box.from_normalized(x0, y0, x1, y1, *size)
        if box.w < MIN_BOX_PX or box.h < MIN_BOX_PX:
            return int(mav.MAV_RESULT_DENIED)
        try:
            self.loop.select_target(CLIENT_ID, box)
        except SupervisorError:
            return int(mav.MAV_RESULT_DENIED)
        with self._lock:
            self._tracking = True
        return int(mav.MAV_RESULT_ACCEPTED)

    def _track_point(self, x: float, y: float, radius: float) -> int:
        mav = self._mav
        size = self.loop.frame_size()
        if size is None:
            return int(mav.MAV_RESULT_TEMPORARILY_REJECTED)
        if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in (x, y)):
            return int(mav.MAV_RESULT_DENIED)
        w, h = size
        asked = radius if math.isfinite(radius) and radius > 0 else 0.0
        try:
            self.loop.select_point(CLIENT_ID, x * w, y * h, max(asked, POINT_SEARCH_MIN) * w)
        except SupervisorError:
            return int(mav.MAV_RESULT_DENIED)
        with self._lock:
            self._tracking = True
        return int(mav.MAV_RESULT_ACCEPTED)

    # ------------------------------------------------------------------ messages out
    def _send(self, msg_id: int) -> None:
        mav = self._mav
        boot_ms = int(time.monotonic() * 1000) & 0xFFFFFFFF
        if msg_id == MSG_CAMERA_INFORMATION:
            size = self.loop.frame_size() or (0, 0)
            flags = mav.CAMERA_CAP_FLAGS_HAS_TRACKING_POINT | mav.CAMERA_CAP_FLAGS_HAS_TRACKING_RECTANGLE
            if self.video is not None:
                flags |= mav.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
            self.link.send("camera_information", boot_ms, list(b"usvdash".ljust(32, b"\0")),
                           list(b"tracking camera".ljust(32, b"\0")), 0, 0.0, 0.0, 0.0,
                           size[0], size[1], 0, flags, 0, b"")
        elif msg_id == MSG_CAMERA_SETTINGS:
            self.link.send("camera_settings", boot_ms, mav.CAMERA_MODE_VIDEO, math.nan, math.nan)
        elif msg_id == MSG_STORAGE_INFORMATION:  # no storage: count 0, not supported
            self.link.send("storage_information", boot_ms, 1, 0, mav.STORAGE_STATUS_NOT_SUPPORTED,
                           0.0, 0.0, 0.0, 0.0, 0.0)
        elif msg_id == MSG_CAMERA_CAPTURE_STATUS:  # idle: neither photos nor recording
            self.link.send("camera_capture_status", boot_ms, 0, 0, 0.0, 0, 0.0)
        elif msg_id in (MSG_VIDEO_STREAM_INFORMATION, MSG_VIDEO_STREAM_STATUS) and self.video is not None:
            self._send_stream(msg_id)

    def _send_stream(self, msg_id: int) -> None:
        assert self.video is not None
        mav, ad = self._mav, self.video.advert()
        flags = mav.VIDEO_STREAM_STATUS_FLAGS_RUNNING if ad.running else 0
        hfov_deg = int(round(ad.hfov_deg))
        if msg_id == MSG_VIDEO_STREAM_STATUS:
            self.link.send("video_stream_status", ad.stream_id, flags, ad.framerate_hz, ad.width_px,
                           ad.height_px, ad.bitrate_bps, 0, hfov_deg)
            return
        kind = mav.VIDEO_STREAM_TYPE_RTPUDP if ad.kind == "rtpudp" else mav.VIDEO_STREAM_TYPE_RTSP
        self.link.send("video_stream_information", ad.stream_id, 1, kind, flags, ad.framerate_hz,
                       ad.width_px, ad.height_px, ad.bitrate_bps, 0, hfov_deg, ad.name.encode()[:32],
                       ad.uri.encode()[:160], mav.VIDEO_STREAM_ENCODING_H264)

    def _status_loop(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            rate = self.status_hz
            if rate is None:  # switched off: wait for a new interval
                self._rate_changed.wait(0.5)
                self._rate_changed.clear()
                next_s = time.monotonic()
                continue
            with contextlib.suppress(LoopUnavailable):  # the status says the loop is gone
                self._send_status()
            next_s += 1.0 / rate
            delay = next_s - time.monotonic()
            if delay <= 0:
                next_s = time.monotonic()
            elif self._rate_changed.wait(delay):  # a new rate starts now
                self._rate_changed.clear()
                next_s = time.monotonic()

    def _send_status(self) -> None:
        nan = math.nan
        box, size = self.loop.tracked_box(), self.loop.frame_size()
        with self._lock:
            tracking = self._tracking
        if box is None or size is None or not tracking:
            self.link.send("camera_tracking_image_status", TRACKING_IDLE, MODE_NONE, 0,
                           nan, nan, nan, nan, nan, nan, nan)
        else:
            w, h = size
            cx, cy = box.center
            self.link.send("camera_tracking_image_status", TRACKING_ACTIVE, MODE_RECTANGLE,
                           TARGET_IN_STATUS, cx / w, cy / h, 0.5 * max(box.w / w, box.h / h),
                           box.x / w, box.y / h, (box.x + box.w) / w, (box.y + box.h) / h)
        self.status_sent += 1
