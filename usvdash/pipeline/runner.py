"""The live loop behind ``usvdash serve``: perception at camera rate, control at a fixed rate.

Two threads, joined only through latest-value slots (never queues), so a slow tracker or a slow
viewer can never stall the thrusters' command stream:

- ``perception``: newest camera frame -> tracker -> guidance -> latest ``GuidanceOutput``;
  also JPEG-encodes the frame with its overlay metadata for the video sockets.
- ``control``: every ``1 / control.rate_hz`` s: safety timeouts -> controller on the latest
  setpoint (expired after ``SETPOINT_MAX_AGE_S``) -> mixer -> safety gate -> actuator; in the
  simulator it then advances the world by one period.

The simulator's clock can run faster than the wall clock (``sim_speed``) for tests.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from usvdash.config import Settings
from usvdash.control import Mixer, available_controllers, make_controller
from usvdash.control.actuators import make_actuator
from usvdash.control.safety import Safety
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.pipeline.encode import encode_video_message
from usvdash.pipeline.guidance import Guidance, GuidanceOutput
from usvdash.pipeline.sources import make_source
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.pipeline.track_quality import TrackQualityMonitor
from usvdash.pipeline.trackers import available as trackers_available
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.sim import World
from usvdash.types import (
    Box,
    CameraFrame,
    CameraIntrinsics,
    Setpoint,
    Thrust,
    TrackResult,
    VehicleState,
    Wrench,
)

log = logging.getLogger(__name__)

SETPOINT_MAX_AGE_S = 1.0
"""A guidance output older than this (wall time) is ignored: a stalled perception thread stops the boat."""


class _RateMeter:
    """Events per second over a sliding window (robust to jitter, unlike a mean of 1/dt)."""

    def __init__(self, window_s: float = 2.0) -> None:
        self._window_s = window_s
        self._ticks: deque[float] = deque()

    def tick(self, now: float) -> None:
        self._ticks.append(now)
        while self._ticks and now - self._ticks[0] > self._window_s:
            self._ticks.popleft()

    @property
    def hz(self) -> float:
        if len(self._ticks) < 2 or self._ticks[-1] <= self._ticks[0]:
            return 0.0
        return (len(self._ticks) - 1) / (self._ticks[-1] - self._ticks[0])


@dataclass
class LoopStats:
    loop_hz: _RateMeter = field(default_factory=_RateMeter)
    camera_hz: _RateMeter = field(default_factory=_RateMeter)
    tracker_ms: float = 0.0
    fault: str | None = None


class LiveLoop:
    """Owns the world, the pipeline objects and the two loop threads."""

    def __init__(self, settings: Settings, *, sim_speed: float = 1.0, bus: TelemetryBus | None = None):
        if not sim_speed > 0:
            raise ConfigError(f"sim_speed must be > 0, got {sim_speed}")
        self.settings = settings
        self.sim_speed = sim_speed
        self.bus = bus or TelemetryBus()
        self.world = World(settings.sim)
        self._world_lock = threading.Lock()
        self.safety = Safety.from_settings(settings)
        self.actuator = make_actuator(
            settings.control.actuator, **self._actuator_params(settings.control.actuator)
        )
        source = settings.pipeline.source
        self.source = make_source(source, **self._source_params(source))
        self.mixer = Mixer(min_n=settings.sim.thrusters.min_n, max_n=settings.sim.thrusters.max_n)
        self._controller_name = settings.control.controller
        self._controller = self._make_controller(self._controller_name)
        self._pending_controller: tuple[str, Any] | None = None
        self.tracker = SwitchableTracker(settings.pipeline.tracker, **settings.pipeline.tracker_params)
        cam = settings.sim.camera
        self.intrinsics = CameraIntrinsics.from_hfov(cam.width_px, cam.height_px, cam.hfov_deg)
        self.guidance = Guidance(settings.pipeline.guidance, self.intrinsics)
        self.stats = LoopStats()
        self.track_quality = TrackQualityMonitor()
        self._guidance_out: GuidanceOutput | None = None
        self._guidance_wall_s = 0.0
        self._pending_target: Box | None = None
        self._target_selected = False
        self._track: TrackResult | None = None
        self._tracker_crashed = False
        self._control_sockets: dict[str, int] = {}
        self._thrust = Thrust.zero()
        self._wrench = Wrench(0.0, 0.0)
        self._seq = 0
        self._actuate_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    # ------------------------------------------------------------------ construction helpers
    def _source_params(self, name: str) -> dict[str, Any]:
        params = dict(self.settings.pipeline.source_params)
        if name == "sim":
            params.update(world=self.world, fps=self.settings.sim.camera.fps, lock=self._world_lock)
        return params

    def _actuator_params(self, name: str) -> dict[str, Any]:
        params = dict(self.settings.control.actuator_params)
        if name == "sim":
            params["world"] = self.world
        return params

    def _make_controller(self, name: str):
        gains = self.settings.control.gains.get(name, {})
        return make_controller(
            name, vehicle=self.settings.sim.vehicle, thrusters=self.settings.sim.thrusters, **gains
        )

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        for name, target in (("perception", self._perception_loop), ("control", self._control_loop)):
            t = threading.Thread(target=target, name=f"usvdash-{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self.actuator.stop()
        close = getattr(self.actuator, "close", None)
        if callable(close):
            close()
        self.source.close()

    # ------------------------------------------------------------------ operator actions
    @property
    def controller_name(self) -> str:
        return self._controller_name

    def select_target(self, box: Box) -> None:
        """Initialise the tracker on the next frame from ``box`` (pixels of the current frame)."""
        self._pending_target = box

    def clear_target(self) -> None:
        self._pending_target = None
        self._target_selected = False
        self._track = None
        self.safety.disarm()

    def estop(self, client_id: str | None) -> None:
        """Latch the e-stop and zero the thrusters now, not at the next control period."""
        with self._actuate_lock:
            self.safety.estop(client_id)
            self._thrust = Thrust.zero()
            self.actuator.stop()

    def switch_tracker(self, name: str) -> None:
        reason = trackers_available().get(name, "unknown")
        if name not in trackers_available():
            raise UnknownNameError("tracker", name, trackers_available())
        if reason is not None:
            raise ConfigError(f"tracker '{name}' is not ready: {reason}")
        self.tracker.switch(name)

    def switch_controller(self, name: str) -> None:
        if name not in available_controllers():
            raise UnknownNameError("controller", name, available_controllers())
        self._pending_controller = (name, self._make_controller(name))

    def arm(self, client_id: str) -> None:
        self.safety.arm(client_id, target_selected=self._target_selected, tracker_healthy=self.tracker_healthy)

    def control_socket_opened(self, client_id: str) -> None:
        self._control_sockets[client_id] = self._control_sockets.get(client_id, 0) + 1

    def control_socket_closed(self, client_id: str) -> None:
        n = self._control_sockets.get(client_id, 1) - 1
        if n <= 0:
            self._control_sockets.pop(client_id, None)
        else:
            self._control_sockets[client_id] = n

    @property
    def tracker_healthy(self) -> bool:
        track = self._track
        return (
            self._target_selected
            and not self._tracker_crashed
            and track is not None
            and track.ok
            and not self.tracker.lost
        )

    # ------------------------------------------------------------------ perception thread
    def _perception_loop(self) -> None:
        while not self._stop.is_set():
            frame = self.source.read()
            if frame is None:
                if self.source.ended:
                    self.stats.fault = "camera: the frame source ended"
                    self._guidance_out = None
                    return
                time.sleep(0.002)
                continue
            rendered_wall_s = time.time()  # glass-to-glass latency starts here
            try:
                self._process_frame(frame, rendered_wall_s)
            except Exception as exc:  # never let perception die silently
                log.exception("perception step failed")
                self.stats.fault = f"perception: {exc}"

    def _process_frame(self, frame: CameraFrame, rendered_wall_s: float) -> None:
        now = time.monotonic()
        self.stats.camera_hz.tick(now)
        track = self._run_tracker(frame)
        with self._world_lock:
            imu, lidar, dvl = self.world.imu(), self.world.lidar(), self.world.dvl()
        out = self.guidance.update(track if self._target_selected else None, imu, lidar, dvl, frame.t_s)
        self._guidance_out, self._guidance_wall_s = out, time.monotonic()
        self.safety.set_target_lost(self._target_selected and out.mode in ("search", "hold"))
        self._seq += 1
        meta = {
            "seq": self._seq,
            "t_wall_s": rendered_wall_s,
            "t_s": frame.t_s,
            "width": frame.image.shape[1],
            "height": frame.image.shape[0],
            "box": list(track.box.as_tuple()) if track and track.box else None,
            "track_state": self._track_state(out),
            "score": None if track is None else _finite_or_none(track.score),
            "range_m": out.range_m,
            "pixel_error_px": list(out.pixel_error_px) if out.pixel_error_px else None,
        }
        quality = self.track_quality.update(track if self._target_selected else None, frame.image.shape,
                                            lost=self.tracker.lost, lost_reason=self.tracker.lost_reason)
        meta["track_quality"], meta["track_quality_reason"] = quality.state, quality.reason
        self.bus.publish("video", encode_video_message(frame.image, meta, self.settings.api.jpeg_quality))
        self.bus.publish("frame_meta", meta)

    def _run_tracker(self, frame: CameraFrame) -> TrackResult | None:
        pending, self._pending_target = self._pending_target, None
        start = time.perf_counter()
        try:
            if pending is not None:
                self.tracker.init(frame.image, pending)
                self._target_selected, self._tracker_crashed = True, False
                self.guidance.reset()
                track = TrackResult(pending, 1.0, True)
            elif self._target_selected and not self._tracker_crashed:
                track = self.tracker.update(frame.image)
            else:
                return None
        except Exception as exc:  # a crashing tracker must never leave thrust on
            log.exception("tracker failed")
            self._tracker_crashed = True
            self.stats.fault = f"tracker {self.tracker.name}: {exc}"
            self.safety.disarm()
            track = TrackResult(None, 0.0, False)
        self.stats.tracker_ms = (time.perf_counter() - start) * 1000.0
        self._track = track
        return track

    def _track_state(self, out: GuidanceOutput | None) -> str:
        if not self._target_selected or out is None:
            return "none"
        return "tracking" if out.mode == "track" else out.mode

    # ------------------------------------------------------------------ control thread
    def _control_loop(self) -> None:
        period_s = 1.0 / self.settings.control.rate_hz
        next_wall = time.monotonic()
        while not self._stop.is_set():
            try:
                self._control_step(period_s)
            except Exception as exc:
                log.exception("control step failed; thrust zeroed")
                self.stats.fault = f"control: {exc}"
                self._thrust = Thrust.zero()
                self.actuator.send(self._thrust)
            next_wall += period_s / self.sim_speed
            delay = next_wall - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_wall = time.monotonic()  # fell behind: do not try to catch up in a burst

    def _control_step(self, period_s: float) -> None:
        self.stats.loop_hz.tick(time.monotonic())
        self.safety.tick()
        auto = self._auto_thrust(period_s)
        if self._pending_controller is not None:  # no setpoint now: nothing to be bumpless about
            self._swap_controller(None, None)
        holder = self.safety.lease_holder
        if holder is None or holder not in self._control_sockets:
            auto = None  # the operator's link is closed: no autonomous thrust
        with self._actuate_lock:  # an e-stop cannot slip between the gate and the send
            self._thrust = self.safety.gate(auto)
            self.actuator.send(self._thrust)
        with self._world_lock:
            self.world.step(self._actuator_command(), period_s)
            usv, target = self.world.usv, self.world.target
        self._publish_telemetry(usv, target)

    def _swap_controller(self, state: VehicleState | None, setpoint: Setpoint | None) -> None:
        """Between two control periods: the new controller starts from reset and, when the
        boat is under way, is preloaded so its first output matches the last wrench."""
        (name, ctrl), self._pending_controller = self._pending_controller, None
        ctrl.reset()
        if state is not None and setpoint is not None:
            ctrl.bumpless(state, setpoint, self._wrench)
        self._controller_name, self._controller = name, ctrl

    def _actuator_command(self) -> Thrust:
        command = getattr(self.actuator, "command", None)
        return command if isinstance(command, Thrust) else self._thrust

    def _auto_thrust(self, period_s: float) -> Thrust | None:
        out = self._guidance_out
        if out is None or out.setpoint is None:
            return None
        if time.monotonic() - self._guidance_wall_s > SETPOINT_MAX_AGE_S / self.sim_speed:
            return None
        with self._world_lock:
            imu, dvl = self.world.imu(), self.world.dvl()
        state = VehicleState(
            psi_rad=imu.yaw_rad, u_m_s=dvl.u_m_s, r_rad_s=imu.yaw_rate_rad_s,
            roll_rad=imu.roll_rad, pitch_rad=imu.pitch_rad, t_s=imu.t_s,
        )
        if self._pending_controller is not None:
            self._swap_controller(state, out.setpoint)
        wrench = self._controller.step(state, out.setpoint, period_s)
        if self._controller.fault:
            self.stats.fault = f"controller {self._controller_name}: {self._controller.fault}"
            return None
        self._wrench = wrench
        return self.mixer.mix(wrench)

    def _publish_telemetry(self, usv: VehicleState, target: Any) -> None:
        out = self._guidance_out
        self.bus.publish(
            "telemetry",
            {
                "type": "telemetry",
                "t_s": usv.t_s,
                "pixel_error_x_px": out.pixel_error_px[0] if out and out.pixel_error_px else None,
                "heading_error_rad": out.heading_error_rad if out else None,
                "range_m": out.range_m if out else None,
                "range_error_m": out.range_error_m if out else None,
                "thrust_left_n": self._thrust.left_n,
                "thrust_right_n": self._thrust.right_n,
                "usv": {"x_m": usv.x_m, "y_m": usv.y_m, "psi_rad": usv.psi_rad, "u_m_s": usv.u_m_s},
                "target": {"x_m": target.x_m, "y_m": target.y_m, "psi_rad": target.psi_rad},
            },
        )

    # ------------------------------------------------------------------ status for the API
    def status(self) -> dict[str, Any]:
        out = self._guidance_out
        age = self.safety.link_age_s
        return {
            "mode": self.safety.mode,
            "armed": self.safety.armed,
            "estop": self.safety.estopped,
            "tracker": self.tracker.name,
            "controller": self._controller_name,
            "track_state": self._track_state(out),
            "target_selected": self._target_selected,
            "lease_holder": self.safety.lease_holder,
            "link_age_s": None if age is None else round(age, 3),
            "loop_hz": round(self.stats.loop_hz.hz / self.sim_speed, 2),
            "camera_hz": round(self.stats.camera_hz.hz / self.sim_speed, 2),
            "tracker_ms": round(self.stats.tracker_ms, 2),
            "t_s": round(self.world.t_s, 3),
            "thrust": {"left_n": self._thrust.left_n, "right_n": self._thrust.right_n},
            "fault": self.stats.fault,
            "sim_speed": self.sim_speed,
        }

    def truth(self) -> dict[str, Any]:
        """Simulator ground truth (for tests and the 3D view): the target's box and range."""
        with self._world_lock:
            box, visibility = self.world.ground_truth_box()
            usv, target = self.world.usv, self.world.target
        range_m = float(np.hypot(target.x_m - usv.x_m, target.y_m - usv.y_m))
        return {
            "box": list(box.as_tuple()) if box else None,
            "visibility": visibility,
            "range_m": range_m,
            "usv": {"x_m": usv.x_m, "y_m": usv.y_m, "psi_rad": usv.psi_rad, "u_m_s": usv.u_m_s},
            "target": {"x_m": target.x_m, "y_m": target.y_m, "psi_rad": target.psi_rad},
        }

    def reset_world(self, seed: int | None = None) -> None:
        """Start the scenario again (optionally with another seed): disarmed, no target."""
        self.clear_target()
        with self._world_lock:
            self.world.reset(seed)
        self.guidance.reset()

    def environment(self) -> dict[str, Any]:
        with self._world_lock:
            return self.world.environment()

    def set_environment(self, **changes: Any) -> dict[str, Any]:
        with self._world_lock:
            self.world.set_environment(**changes)
            return self.world.environment()

    def frame_size(self) -> tuple[int, int]:
        return self.intrinsics.width_px, self.intrinsics.height_px


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


__all__ = ["LiveLoop", "SETPOINT_MAX_AGE_S"]
