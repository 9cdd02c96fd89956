"""A pymavlink ground station that follows QGroundControl's camera rules, for the router tests.

What it copies from QGroundControl (MultiVehicleManager, QGCCameraManager, VehicleCameraControl):

- a vehicle exists only after a HEARTBEAT from component 1 (MAV_COMP_ID_AUTOPILOT1) that is not
  a ground station; a camera only after a HEARTBEAT from component 100-105 of that same system,
  heard on the vehicle's link (this station has one link: the router's);
- the camera is asked for CAMERA_INFORMATION by MAV_CMD_REQUEST_MESSAGE(259), the older
  MAV_CMD_REQUEST_CAMERA_INFORMATION on every other retry; then CAMERA_SETTINGS (260),
  VIDEO_STREAM_INFORMATION (269, only with CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM),
  CAMERA_CAPTURE_STATUS (262) and STORAGE_INFORMATION (261), each alternating with its legacy
  command and retried on a refusal;
- tracking: TRACK_RECTANGLE / TRACK_POINT (radius: the marker's 20 screen pixels over the view's
  width) each followed by SET_MESSAGE_INTERVAL(275, 500000); STOP_TRACKING followed by
  SET_MESSAGE_INTERVAL(275, -1).

It sends its GCS heartbeat at 1 Hz from the thread that reads (system 255, component 190).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from usvdash.mavlink.link import mavutil

CAMERA_COMPONENTS = range(100, 106)  # MAV_COMP_ID_CAMERA .. CAMERA6
REQUESTS = ((260, 522, "CAMERA_SETTINGS"), (262, 527, "CAMERA_CAPTURE_STATUS"),
            (261, 525, "STORAGE_INFORMATION"))


class QgcEmulator:
    """QGroundControl's discovery and tracking sequence on one UDP port (``udpin``, any free one)."""

    def __init__(self, view_width_px: int = 1280) -> None:
        mu = mavutil()
        self.mav = mu.mavlink
        self.conn: Any = mu.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                               source_component=190, dialect="ardupilotmega")
        self.view_width_px = view_width_px
        self.vehicle: int | None = None
        self.camera: tuple[int, int] | None = None
        self.refusals: list[tuple[int, int]] = []
        """(command, result) of every acknowledgement other than ACCEPTED."""
        self._last_hb = 0.0

    @property
    def port(self) -> int:
        return int(self.conn.port.getsockname()[1])

    def close(self) -> None:
        self.conn.close()

    def _heartbeat(self) -> None:
        if time.monotonic() - self._last_hb >= 1.0:
            self._last_hb = time.monotonic()
            self.conn.mav.heartbeat_send(self.mav.MAV_TYPE_GCS, self.mav.MAV_AUTOPILOT_INVALID,
                                         0, 0, self.mav.MAV_STATE_ACTIVE)

    def recv(self, pred: Callable[[Any], bool], timeout_s: float) -> Any:
        """The first message ``pred`` takes within ``timeout_s``, else None; heartbeats go out."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self._heartbeat()
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self._watch(msg)
            if pred(msg):
                return msg
        return None

    def _watch(self, msg: Any) -> None:
        """QGroundControl's rules for a new vehicle and a new camera."""
        if msg.get_type() != "HEARTBEAT":
            return
        sys_id, comp_id = msg.get_srcSystem(), msg.get_srcComponent()
        if self.vehicle is None and comp_id == 1 and msg.type != self.mav.MAV_TYPE_GCS:
            self.vehicle = sys_id
        if self.vehicle == sys_id and comp_id in CAMERA_COMPONENTS and self.camera is None:
            self.camera = (sys_id, comp_id)

    def command(self, target: tuple[int, int], command: int, *params: float,
                timeout_s: float = 1.0) -> int | None:
        """COMMAND_LONG and its COMMAND_ACK's result (None: no acknowledgement)."""
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(*target, command, 0, *values)
        ack = self.recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command
                        and m.get_srcSystem() == target[0] and m.get_srcComponent() == target[1],
                        timeout_s)
        if ack is None:
            return None
        if ack.result != self.mav.MAV_RESULT_ACCEPTED:
            self.refusals.append((command, int(ack.result)))
        return int(ack.result)

    def discover(self, timeout_s: float = 15.0) -> tuple[int, int]:
        """Wait for the vehicle and its camera, as QGroundControl does; returns the camera's ids."""
        self.recv(lambda m: self.camera is not None, timeout_s)
        if self.vehicle is None:
            raise AssertionError("no HEARTBEAT from component 1 (an autopilot): no vehicle")
        if self.camera is None:
            raise AssertionError(f"no camera HEARTBEAT from system {self.vehicle}")
        return self.camera

    def request(self, msg_id: int, legacy: int, kind: str, tries: int = 4) -> Any:
        """Ask for ``kind`` by REQUEST_MESSAGE, the legacy command every other try; None if never."""
        assert self.camera is not None
        for attempt in range(tries):
            if attempt % 2 == 0:
                self.command(self.camera, self.mav.MAV_CMD_REQUEST_MESSAGE, msg_id)
            else:
                self.command(self.camera, legacy, 1)
            got = self.recv(lambda m: m.get_type() == kind, 1.0)
            if got is not None:
                return got
        return None

    def camera_sequence(self) -> dict[str, Any]:
        """CAMERA_INFORMATION, then what QGroundControl asks next: ``{kind: message or None}``."""
        info = self.request(259, self.mav.MAV_CMD_REQUEST_CAMERA_INFORMATION, "CAMERA_INFORMATION")
        got: dict[str, Any] = {"CAMERA_INFORMATION": info}
        if info is None:
            return got
        for msg_id, legacy, kind in REQUESTS:
            got[kind] = self.request(msg_id, legacy, kind)
        if info.flags & self.mav.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM:
            got["VIDEO_STREAM_INFORMATION"] = self.request(
                269, self.mav.MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION, "VIDEO_STREAM_INFORMATION")
        return got

    def track_rectangle(self, x0: float, y0: float, x1: float, y1: float) -> int | None:
        assert self.camera is not None
        result = self.command(self.camera, self.mav.MAV_CMD_CAMERA_TRACK_RECTANGLE, x0, y0, x1, y1)
        self.command(self.camera, self.mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, 500000)
        return result

    def track_point(self, x: float, y: float) -> int | None:
        assert self.camera is not None
        radius = 20.0 / self.view_width_px
        result = self.command(self.camera, self.mav.MAV_CMD_CAMERA_TRACK_POINT, x, y, radius)
        self.command(self.camera, self.mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, 500000)
        return result

    def stop_tracking(self) -> int | None:
        assert self.camera is not None
        result = self.command(self.camera, self.mav.MAV_CMD_CAMERA_STOP_TRACKING)
        self.command(self.camera, self.mav.MAV_CMD_SET_MESSAGE_INTERVAL, 275, -1)
        return result

    def status(self, timeout_s: float = 3.0) -> Any:
        return self.recv(lambda m: m.get_type() == "CAMERA_TRACKING_IMAGE_STATUS", timeout_s)
