"""The fake autopilot's main loop: physics, telemetry streams, commands, the camera.

On the wall clock: the world steps every ``1 / physics_hz`` with the thrust ``BoatControl``
gives; each telemetry stream goes out at its own rate (the defaults below, or what
``MAV_CMD_SET_MESSAGE_INTERVAL`` asked for); commands are acknowledged (``COMMAND_ACK``); the
camera renders at ``fps`` into the MJPEG server. ``truth()`` and ``log()`` give the ground truth
(poses, box, range, mode) that tests and demos score against; the dashboard never sees them.

Where ArduPilot Rover behaves in a way a client must cope with, the fake does the same (seen on
Rover SITL, docs/hardware.md): a stream faster than 0.8 of its loop rate (``physics_hz``) is
DENIED with Rover's STATUSTEXT; intervals asked while it boots (``boot_s``: only heartbeats go
out) are reset to its defaults when it starts sending; until its GPS fix (``gps_fix_s``)
GLOBAL_POSITION_INT reads lat = lon = 0 and there is no LOCAL_POSITION_NED, then the EKF origin
comes in GPS_GLOBAL_ORIGIN and HOME_POSITION (also on MAV_CMD_REQUEST_MESSAGE); arming before
``ekf_ready_s`` is refused with MAV_RESULT_FAILED, the reason only in a STATUSTEXT.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from usvdash.config import Settings
from usvdash.fakeap.boat import SUPPORTED_MODES, Autopilot, BoatControl
from usvdash.fakeap.fence import FakeFence, answer
from usvdash.fakeap.lossy import LossyEndpoint
from usvdash.mavlink import frames
from usvdash.mavlink.rover import (
    MAV_FRAME_BODY_NED,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MODE_NAMES,
    MODES,
)
from usvdash.sim.world import World
from usvdash.types import LaserScan, Thrust

log = logging.getLogger(__name__)

STREAM_DEFAULTS_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0, "ATTITUDE": 10.0, "LOCAL_POSITION_NED": 5.0, "GLOBAL_POSITION_INT": 2.0,
    "VFR_HUD": 2.0, "DISTANCE_SENSOR": 5.0, "OBSTACLE_DISTANCE": 2.0,
}
ORIGIN_LATLON = (47.3667, 8.55)  # the EKF origin: LOCAL_POSITION_NED's zero
PREARM_TEXT = "PreArm: AHRS: waiting for home"  # one of Rover's reasons while its EKF starts


def obstacle_sectors(scan: LaserScan, max_cm: int) -> list[int]:
    """The scan as OBSTACLE_DISTANCE's 72 sectors of 5 deg, clockwise from the stern (sector
    ``i`` centred ``-180 + 5 i`` deg FRD): the nearest return per sector in cm, ``max_cm + 1``
    where beams looked and found nothing, UINT16_MAX outside the field of view."""
    frd_deg = np.degrees(-scan.angles_rad())
    index = np.round((frd_deg + 180.0) / 5.0).astype(int) % 72
    out = np.full(72, 65535.0)
    out[np.unique(index)] = max_cm + 1
    ok = scan.valid()
    cm = np.minimum(np.round(scan.ranges_m[ok].astype(np.float64) * 100.0), max_cm)
    np.minimum.at(out, index[ok], cm)
    return [int(v) for v in out]


@dataclass
class FakeOptions:
    """How the fake autopilot behaves.

    ``loss`` and ``latency_s`` apply to each direction of the MAVLink link; ``refuse_modes``
    lists modes whose change it refuses (MAV_RESULT_DENIED); ``rangefinder_half_fov_rad`` is the
    forward rangefinder's half beam width.
    """

    mavlink: str = "udpin:127.0.0.1:14550"
    http_host: str = "127.0.0.1"
    http_port: int = 8090
    loss: float = 0.0
    latency_s: float = 0.0
    seed: int = 0
    physics_hz: float = 50.0
    fps: float = 15.0
    jpeg_quality: int = 80
    refuse_modes: tuple[str, ...] = ()
    rangefinder_half_fov_rad: float = 0.2
    rangefinder_max_m: float = 30.0
    gcs_failsafe_s: float = 5.0
    boot_s: float = 0.5
    gps_fix_s: float = 1.0
    ekf_ready_s: float = 1.5
    log_hz: float = 10.0
    fence: FakeFence | None = None
    """The geofence it serves (FENCE_* parameters and the fence mission); None: FENCE_ENABLE 0."""
    extra: dict[str, Any] = field(default_factory=dict)


class FakeAutopilot:
    """The world, the autopilot and its links, running in threads until ``close()``."""

    def __init__(self, settings: Settings, options: FakeOptions) -> None:
        self.settings, self.options = settings, options
        self.world = World(settings.sim, seed=options.seed, vehicle=settings.simulated_vehicle)
        self.lock = threading.RLock()
        self.ap = Autopilot()
        self.control = BoatControl(self.world.vehicle)
        self.link = LossyEndpoint(options.mavlink, loss=options.loss, latency_s=options.latency_s,
                                  seed=options.seed)
        self.mav = self.link.mavlink
        self.rates_hz = dict(STREAM_DEFAULTS_HZ)
        self._next_s = {name: 0.0 for name in self.rates_hz}
        self._t0 = time.monotonic()
        self._gcs_heartbeat_s = -math.inf
        self._booted = False
        self._origin_sent = False
        self._global_sent: tuple[float, float] | None = None  # the last GLOBAL_POSITION_INT (deg)
        self.received: dict[str, int] = {}
        self.events: list[tuple[float, str]] = []
        self._log: dict[str, list[Any]] = {k: [] for k in (
            "t_s", "range_m", "visibility", "mode", "armed", "thrust_left_n", "thrust_right_n",
            "x_m", "y_m", "target_x_m", "target_y_m")}
        self._next_log_s = 0.0
        self._jpeg: bytes | None = None
        self._frame_seq = 0
        self._frame_cond = threading.Condition()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._physics_loop, name="fakeap-physics", daemon=True),
                         threading.Thread(target=self._camera_loop, name="fakeap-camera", daemon=True)]

    def start(self) -> None:
        for t in self._threads:
            t.start()

    def close(self) -> None:
        self._stop.set()
        with self._frame_cond:
            self._frame_cond.notify_all()
        for t in self._threads:
            t.join(timeout=2.0)
        self.link.close()

    # ------------------------------------------------------------------ what tests read
    def now_s(self) -> float:
        return time.monotonic() - self._t0

    def truth(self) -> dict[str, Any]:
        with self.lock:
            box, visibility = self.world.ground_truth_box()
            usv, target = self.world.usv, self.world.target
            thrust = self.world.applied_thrust
            k = self.world.intrinsics
            return {
                "t_s": self.world.t_s,
                "box": list(box.as_tuple()) if box else None,
                "visibility": visibility,
                "frame_size": [k.width_px, k.height_px],
                "range_m": math.hypot(target.x_m - usv.x_m, target.y_m - usv.y_m),
                "usv": {"x_m": usv.x_m, "y_m": usv.y_m, "psi_rad": usv.psi_rad, "u_m_s": usv.u_m_s,
                        "r_rad_s": usv.r_rad_s},
                "target": {"x_m": target.x_m, "y_m": target.y_m, "psi_rad": target.psi_rad},
                "mode": self.ap.mode, "armed": self.ap.armed,
                "guided": [self.ap.guided_u_m_s, self.ap.guided_r_rad_s],
                "thrust": [thrust.left_n, thrust.right_n],
                "received": dict(self.received),
                "link": {"sent": self.link.sent, "dropped_out": self.link.dropped_out,
                         "received": self.link.received, "dropped_in": self.link.dropped_in,
                         "loss": self.link.loss, "latency_s": self.link.latency_s,
                         "silent": self.link.silent},
                "events": self.events[-30:],
                "global_position_int": self._global_sent,
            }

    def log(self) -> dict[str, list[Any]]:
        with self.lock:
            return {k: list(v) for k, v in self._log.items()}

    def set_faults(self, *, silent: bool | None = None, loss: float | None = None,
                   latency_s: float | None = None, refuse_modes: list[str] | None = None) -> None:
        """Change the link's faults at run time (the HTTP ``/control`` endpoint)."""
        if silent is not None:
            self.link.silent = bool(silent)
        if loss is not None:
            self.link.loss = float(loss)
        if latency_s is not None:
            self.link.latency_s = float(latency_s)
        if refuse_modes is not None:
            self.options.refuse_modes = tuple(refuse_modes)

    def latest_jpeg(self, after_seq: int, timeout_s: float) -> tuple[int, bytes | None]:
        """The newest frame once it is newer than ``after_seq`` (or None after ``timeout_s``)."""
        with self._frame_cond:
            self._frame_cond.wait_for(lambda: self._frame_seq > after_seq or self._stop.is_set(),
                                      timeout=timeout_s)
            return self._frame_seq, self._jpeg if self._frame_seq > after_seq else None

    # ------------------------------------------------------------------ threads
    def _physics_loop(self) -> None:
        period = 1.0 / self.options.physics_hz
        next_s = time.monotonic()
        last = self.now_s()
        while not self._stop.is_set():
            now = self.now_s()
            dt_s, last = min(max(now - last, 0.0), 0.1), now  # the world keeps the wall's pace
            for msg in self.link.poll():
                try:
                    self._handle(msg, now)
                except Exception:
                    log.exception("fake autopilot: message %s failed", msg.get_type())
            with self.lock:
                if self.ap.armed and now - self._gcs_heartbeat_s > self.options.gcs_failsafe_s \
                        and self.ap.mode != "HOLD":
                    self._set_mode("HOLD", now, "GCS failsafe: no ground-station heartbeat")
                thrust = self.control.thrust(self.ap, self.world.usv, now)
                self.world.step(thrust, dt_s)
                self._record(now, thrust)
            try:
                self._stream(now)
            except Exception:  # one bad message must not stop the boat's telemetry
                log.exception("fake autopilot: telemetry failed")
            next_s += period
            delay = next_s - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_s = time.monotonic()

    def _camera_loop(self) -> None:
        period = 1.0 / self.options.fps
        next_s = time.monotonic()
        quality = [cv2.IMWRITE_JPEG_QUALITY, self.options.jpeg_quality]
        while not self._stop.is_set():
            with self.lock:
                frame = self.world.render()
            ok, buf = cv2.imencode(".jpg", frame.image, quality)
            if ok:
                with self._frame_cond:
                    self._jpeg = buf.tobytes()
                    self._frame_seq += 1
                    self._frame_cond.notify_all()
            next_s += period
            delay = next_s - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_s = time.monotonic()

    # ------------------------------------------------------------------ MAVLink in
    def _handle(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        self.received[kind] = self.received.get(kind, 0) + 1
        mav = self.mav
        if kind == "HEARTBEAT":
            if msg.type == mav.MAV_TYPE_GCS:
                self._gcs_heartbeat_s = now
        elif kind == "COMMAND_LONG":
            result = self._command(msg, now)
            self.link.send("command_ack", msg.command, result, 0, 0, msg.get_srcSystem(),
                           msg.get_srcComponent())
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            with self.lock:
                if self.ap.mode == "GUIDED" and msg.coordinate_frame == MAV_FRAME_BODY_NED:
                    self.ap.guided_u_m_s = float(msg.vx)
                    self.ap.guided_r_rad_s = frames.rate_frd_to_flu(float(msg.yaw_rate))
                    self.ap.guided_at_s = now
        elif kind in ("PARAM_REQUEST_READ", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_ACK"):
            answer(self.options.fence, ORIGIN_LATLON, msg, self.link.send,
                   (msg.get_srcSystem(), msg.get_srcComponent()))
        elif kind == "RC_CHANNELS_OVERRIDE":
            with self.lock:
                if msg.chan1_raw not in (0, 65535):
                    self.ap.rc_steer_us = int(msg.chan1_raw)
                if msg.chan3_raw not in (0, 65535):
                    self.ap.rc_throttle_us = int(msg.chan3_raw)
                self.ap.rc_at_s = now

    def _command(self, msg: Any, now: float) -> int:
        mav = self.mav
        cmd = int(msg.command)
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = mav.mavlink_map[int(msg.param1)].msgname if int(msg.param1) in mav.mavlink_map else None
            if name not in self.rates_hz:
                self._status_text(6, f"No ap_message for mavlink id ({int(msg.param1)})")
                return int(mav.MAV_RESULT_DENIED)
            interval_us = float(msg.param2)
            if 0 < interval_us < 1e6 / (0.8 * self.options.physics_hz):
                self._status_text(6, f"Requested rate for message ID {int(msg.param1)} too fast."
                                  " Increase SCHED_LOOP_RATE")
                return int(mav.MAV_RESULT_DENIED)
            self.rates_hz[name] = (0.0 if interval_us < 0 else STREAM_DEFAULTS_HZ[name]
                                   if interval_us == 0 else 1e6 / interval_us)
            return int(mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_DO_SET_MODE:
            name = MODE_NAMES.get(int(msg.param2))
            if name not in SUPPORTED_MODES:
                return int(mav.MAV_RESULT_UNSUPPORTED)
            if name in self.options.refuse_modes:
                self._event(now, f"refused mode {name}")
                return int(mav.MAV_RESULT_DENIED)
            with self.lock:
                self._set_mode(name, now, "commanded")
            return int(mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            self._send_origin(now, (int(msg.param1),))
            return int(mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = float(msg.param1) >= 0.5
            if arm and not self.ap.armed and now < self.options.ekf_ready_s:
                self._status_text(2, PREARM_TEXT)
                return int(mav.MAV_RESULT_FAILED)
            with self.lock:
                if arm != self.ap.armed:
                    self.ap.armed = arm
                    self._event(now, "armed" if arm else "disarmed")
            return int(mav.MAV_RESULT_ACCEPTED)
        return int(mav.MAV_RESULT_UNSUPPORTED)

    def _set_mode(self, name: str, now: float, why: str) -> None:
        if name != self.ap.mode:
            self.ap.mode = name
            self._event(now, f"mode {name} ({why})")

    def _event(self, now: float, text: str) -> None:
        self.events.append((round(now, 3), text))
        del self.events[:-200]

    # ------------------------------------------------------------------ MAVLink out
    def _stream(self, now: float) -> None:
        if not self._booted:
            if now < self.options.boot_s:
                if now >= self._next_s["HEARTBEAT"]:
                    self._next_s["HEARTBEAT"] = now + 1.0
                    with self.lock:
                        self._send_stream("HEARTBEAT", now)
                return
            self._booted = True  # Rover's first send cycle: intervals back to its defaults
            self.rates_hz = dict(STREAM_DEFAULTS_HZ)
        if now >= self.options.gps_fix_s and not self._origin_sent:
            self._origin_sent = True
            self._send_origin(now)
        for name, hz in self.rates_hz.items():
            if hz <= 0 or now < self._next_s[name]:
                continue
            self._next_s[name] = max(self._next_s[name] + 1.0 / hz, now)
            with self.lock:
                self._send_stream(name, now)

    def _send_stream(self, name: str, now: float) -> None:
        mav, w = self.mav, self.world
        boot_ms = int(now * 1000) & 0xFFFFFFFF
        usv = w.usv
        if name == "HEARTBEAT":
            base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if self.ap.armed else 0)
            booting = now < self.options.boot_s  # Rover: INITIALISING and CALIBRATING while it starts
            self.link.send("heartbeat", mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                           base, MODES["INITIALISING"] if booting else self.ap.custom_mode,
                           mav.MAV_STATE_CALIBRATING if booting else mav.MAV_STATE_ACTIVE, 3)
        elif name == "ATTITUDE":
            imu = w.imu()
            roll, pitch = frames.attitude_flu_to_ned(imu.roll_rad, imu.pitch_rad)
            self.link.send("attitude", boot_ms, roll, pitch, frames.psi_to_yaw_ned(imu.yaw_rad),
                           0.0, 0.0, frames.rate_frd_to_flu(imu.yaw_rate_rad_s))
        elif name in ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "VFR_HUD"):
            ve = usv.u_m_s * math.cos(usv.psi_rad) - usv.v_m_s * math.sin(usv.psi_rad)
            vn = usv.u_m_s * math.sin(usv.psi_rad) + usv.v_m_s * math.cos(usv.psi_rad)
            xn, ye, zd = frames.enu_to_ned(usv.x_m, usv.y_m, 0.0)
            vxn, vye, vzd = frames.enu_to_ned(ve, vn, 0.0)
            yaw_deg = math.degrees(frames.psi_to_yaw_ned(usv.psi_rad)) % 360.0
            fixed = now >= self.options.gps_fix_s
            if name == "LOCAL_POSITION_NED":
                if fixed:  # no local position before the EKF has an origin
                    self.link.send("local_position_ned", boot_ms, xn, ye, zd, vxn, vye, vzd)
            elif name == "GLOBAL_POSITION_INT":
                lat, lon = frames.local_enu_to_latlon(usv.x_m, usv.y_m, *ORIGIN_LATLON)
                if not fixed:
                    lat = lon = 0.0  # what Rover sends before a fix
                self._global_sent = (int(lat * 1e7) * 1e-7, int(lon * 1e7) * 1e-7)
                self.link.send("global_position_int", boot_ms, int(lat * 1e7), int(lon * 1e7), 0, 0,
                               int(vxn * 100), int(vye * 100), 0, int(yaw_deg * 100) % 36000)
            else:
                thrust = w.applied_thrust
                throttle = int(min(100, abs(thrust.left_n + thrust.right_n)))  # % of 2 x 50 N, unsigned
                self.link.send("vfr_hud", math.hypot(ve, vn), math.hypot(ve, vn), int(yaw_deg),
                               throttle, 0.0, 0.0)
        elif name == "DISTANCE_SENSOR":
            max_cm = int(self.options.rangefinder_max_m * 100)
            ahead = [r for r, b in self._returns() if abs(b) <= self.options.rangefinder_half_fov_rad]
            current = int(round(min(ahead) * 100)) if ahead else max_cm
            self.link.send("distance_sensor", boot_ms, 20, max_cm, min(current, max_cm),
                           mav.MAV_DISTANCE_SENSOR_LASER, 0, 0, 0,
                           2.0 * self.options.rangefinder_half_fov_rad, 0.05)
        elif name == "OBSTACLE_DISTANCE":
            lidar = self.settings.sim.lidar
            max_cm = int(lidar.range_max_m * 100)
            sectors = obstacle_sectors(w.scan(), max_cm)
            self.link.send("obstacle_distance", int(now * 1e6), mav.MAV_DISTANCE_SENSOR_LASER,
                           sectors, 5, max(1, int(lidar.range_min_m * 100)), max_cm, 5.0,
                           -180.0, mav.MAV_FRAME_BODY_FRD)

    def _send_origin(self, now: float, which: tuple[int, ...] = (49, 242)) -> None:
        """GPS_GLOBAL_ORIGIN and HOME_POSITION (home at the origin) once the GPS has a fix."""
        if now < self.options.gps_fix_s:
            return
        lat, lon = (int(v * 1e7) for v in ORIGIN_LATLON)
        if 49 in which:
            self.link.send("gps_global_origin", lat, lon, 0, int(now * 1e6))
        if 242 in which:
            self.link.send("home_position", lat, lon, 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                           0.0, 0.0, 0.0, int(now * 1e6))

    def _status_text(self, severity: int, text: str) -> None:
        """A STATUSTEXT in Rover's 50-character chunks (one ``id`` when there are several)."""
        chunks = [text[i:i + 50] for i in range(0, len(text), 50)] or [""]
        text_id = 1 + len(self.events) % 255 if len(chunks) > 1 else 0
        for seq, chunk in enumerate(chunks):
            self.link.send("statustext", severity, chunk.encode(), text_id, seq)

    def _returns(self) -> list[tuple[float, float]]:
        """The simulated LiDAR's returns: (range_m, bearing FLU), target first."""
        reading = self.world.lidar()
        out = list(reading.obstacles)
        if reading.range_m is not None and reading.bearing_rad is not None:
            out.insert(0, (reading.range_m, reading.bearing_rad))
        return out

    def _record(self, now: float, thrust: Thrust) -> None:
        if now < self._next_log_s:
            return
        self._next_log_s = now + 1.0 / self.options.log_hz
        usv, target = self.world.usv, self.world.target
        _, visibility = self.world.ground_truth_box()
        row = {"t_s": round(now, 3), "range_m": math.hypot(target.x_m - usv.x_m, target.y_m - usv.y_m),
               "visibility": visibility, "mode": self.ap.mode, "armed": self.ap.armed,
               "thrust_left_n": thrust.left_n, "thrust_right_n": thrust.right_n,
               "x_m": usv.x_m, "y_m": usv.y_m, "target_x_m": target.x_m, "target_y_m": target.y_m}
        for k, v in row.items():
            self._log[k].append(v)
