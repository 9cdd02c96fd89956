"""usvdash as a MAVLink camera: QGroundControl picks the target in its own video view.

With ``usvdash serve --gcs <connection>`` (``api.gcs_connection``) usvdash speaks MAVLink as a
camera component (``MAV_COMP_ID_CAMERA`` = 100 on the boat's system id, REFERENCE.md 6):

- ``HEARTBEAT`` at 1 Hz (``MAV_TYPE_CAMERA``); ``CAMERA_INFORMATION`` with
  ``CAMERA_CAP_FLAGS_HAS_TRACKING_POINT | ..._RECTANGLE`` at start and when asked
  (``MAV_CMD_REQUEST_MESSAGE`` 259, or the older ``MAV_CMD_REQUEST_CAMERA_INFORMATION``);
- ``MAV_CMD_CAMERA_TRACK_RECTANGLE`` (2005: top-left x, y, bottom-right x, y, normalised 0..1),
  ``MAV_CMD_CAMERA_TRACK_POINT`` (2004: x, y, radius, normalised; the box is a proposal around
  the pixel, ``usvdash.pipeline.proposal``) and ``MAV_CMD_CAMERA_STOP_TRACKING`` (2010), each
  answered by ``COMMAND_ACK``: ACCEPTED, DENIED (another operator holds the lease, a box side
  under 4 px, values outside 0..1), TEMPORARILY_REJECTED (no frame yet);
- ``CAMERA_TRACKING_IMAGE_STATUS`` (275) at ``api.gcs_status_hz`` (>= 10 Hz, faster when the
  station asks with ``MAV_CMD_SET_MESSAGE_INTERVAL``): the tracked rectangle normalised, its
  centre as the point, NaN and ``idle`` when nothing is tracked.

The station is one more operator client (``client_id`` "gcs"): the lease and the supervisor's
rules apply to it as to the page (``LiveLoop.select_target`` / ``clear_target``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any, Protocol

from usvdash.control.supervisor import SupervisorError
from usvdash.mavlink.link import MavlinkLink
from usvdash.types import Box

log = logging.getLogger(__name__)

CLIENT_ID = "gcs"
MIN_BOX_PX = 4.0  # a side shorter than this is a slip of the mouse, not a target
MSG_CAMERA_INFORMATION = 259
TRACKING_IDLE, TRACKING_ACTIVE = 0, 1
MODE_NONE, MODE_POINT, MODE_RECTANGLE = 0, 1, 2
TARGET_IN_STATUS = 4


class TrackingFacade(Protocol):
    """What the camera needs of the live loop (``usvdash.live.LiveLoop``)."""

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
            ("udpout:127.0.0.1:14550": QGroundControl listens on 14550).
        system_id: the boat's MAVLink system id (the camera is a component of it).
        status_hz: tracking-status rate (at least 10 Hz).
    """

    def __init__(self, loop: TrackingFacade, connection: str, *, system_id: int = 1,
                 status_hz: float = 10.0) -> None:
        self.loop = loop
        self.status_hz = max(10.0, float(status_hz))
        self.link = MavlinkLink(connection, source_system=system_id, source_component=100,
                                target_system=255, target_component=0, heartbeat_type=30,
                                accept_any=True)
        mav = self.link.mavlink
        self._mav = mav
        self._mode = MODE_NONE
        self._point_radius = math.nan
        self._lock = threading.Lock()
        self.status_sent = 0
        self._info_due = False
        self._stop = threading.Event()
        self.link.add_listener(self._on_message)
        self._send_information()
        self._thread = threading.Thread(target=self._status_loop, name="gcs-camera", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.link.close()

    # ------------------------------------------------------------------ commands in
    def _on_message(self, msg: Any) -> None:
        if msg.get_type() != "COMMAND_LONG" or msg.target_component not in (0, 100):
            return
        result = self._command(msg)
        if result is not None:
            self.link.send("command_ack", msg.command, result, 0, 0, msg.get_srcSystem(),
                           msg.get_srcComponent())
        if self._info_due:  # the asked-for message follows its acknowledgement
            self._info_due = False
            self._send_information()

    def _command(self, msg: Any) -> int | None:
        mav = self._mav
        cmd = int(msg.command)
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == MSG_CAMERA_INFORMATION \
                or cmd == getattr(mav, "MAV_CMD_REQUEST_CAMERA_INFORMATION", -1):
            self._info_due = True
            return int(mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL \
                and int(msg.param1) == mav.MAVLINK_MSG_ID_CAMERA_TRACKING_IMAGE_STATUS:
            if msg.param2 > 0:
                self.status_hz = max(10.0, 1e6 / float(msg.param2))
            return int(mav.MAV_RESULT_ACCEPTED)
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
                self._mode = MODE_NONE
            return int(mav.MAV_RESULT_ACCEPTED)
        if msg.target_component == 100:
            return int(mav.MAV_RESULT_UNSUPPORTED)
        return None  # broadcast commands for someone else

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
            self._mode = MODE_RECTANGLE
        return int(mav.MAV_RESULT_ACCEPTED)

    def _track_point(self, x: float, y: float, radius: float) -> int:
        mav = self._mav
        size = self.loop.frame_size()
        if size is None:
            return int(mav.MAV_RESULT_TEMPORARILY_REJECTED)
        if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in (x, y)):
            return int(mav.MAV_RESULT_DENIED)
        w, h = size
        radius_px = (radius if math.isfinite(radius) and radius > 0 else 0.1) * w
        try:
            self.loop.select_point(CLIENT_ID, x * w, y * h, radius_px)
        except SupervisorError:
            return int(mav.MAV_RESULT_DENIED)
        with self._lock:
            self._mode, self._point_radius = MODE_POINT, radius
        return int(mav.MAV_RESULT_ACCEPTED)

    # ------------------------------------------------------------------ messages out
    def _send_information(self) -> None:
        mav = self._mav
        size = self.loop.frame_size() or (0, 0)
        flags = mav.CAMERA_CAP_FLAGS_HAS_TRACKING_POINT | mav.CAMERA_CAP_FLAGS_HAS_TRACKING_RECTANGLE
        self.link.send("camera_information", int(time.monotonic() * 1000) & 0xFFFFFFFF,
                       list(b"usvdash".ljust(32, b"\0")), list(b"tracking camera".ljust(32, b"\0")),
                       0, 0.0, 0.0, 0.0, size[0], size[1], 0, flags, 0, b"")

    def _status_loop(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            self._send_status()
            next_s += 1.0 / self.status_hz
            delay = next_s - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_s = time.monotonic()

    def _send_status(self) -> None:
        nan = math.nan
        box, size = self.loop.tracked_box(), self.loop.frame_size()
        with self._lock:
            mode = self._mode
        if box is None or size is None or mode == MODE_NONE:
            self.link.send("camera_tracking_image_status", TRACKING_IDLE, MODE_NONE, 0,
                           nan, nan, nan, nan, nan, nan, nan)
        else:
            w, h = size
            cx, cy = box.center
            self.link.send("camera_tracking_image_status", TRACKING_ACTIVE, mode, TARGET_IN_STATUS,
                           cx / w, cy / h, 0.5 * max(box.w / w, box.h / h),
                           box.x / w, box.y / h, (box.x + box.w) / w, (box.y + box.h) / h)
        self.status_sent += 1
