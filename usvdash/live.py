"""The composition root: one world backend + perception + control + supervisor, and two clocks.

``LiveLoop`` is the one loop core. ``usvdash serve`` runs it in two threads on the wall clock
(perception at the camera's rate, control at ``control.rate_hz``), joined only by a latest-value
slot, so a slow tracker or viewer never stalls the thrusters' command stream. ``usvdash trial``
steps the same object on the simulator's clock (``perceive_once``/``control_once``), so a trial
runs the same supervisor and loss handling as the boat.

Frame -> thrust, and the one file for each job (docs/architecture.md):
``pipeline/sources`` (a frame) -> ``pipeline/perception`` (tracker, loss verdict, guidance) ->
``control/loop`` (controller, mixer) -> ``control/supervisor/gate`` (what may reach the thrusters)
-> ``control/actuators`` (the thrust), with the world behind ``world.WorldBackend``.

The operator's commands come in through the methods below (the API calls nothing else); those
that steer or change the world need the control lease when someone holds it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from usvdash.chart_view import chart_info, geo_source, target_uncertainty
from usvdash.config import KeepInSettings, Settings, with_scenario_keep_in
from usvdash.control import Mixer, available_controllers, make_controller
from usvdash.control.actuators import make_actuator
from usvdash.control.actuators.registry import ACTUATORS
from usvdash.control.base import Controller
from usvdash.control.loop import ControlLoop, ControlOutput
from usvdash.control.supervisor import Supervisor, TrackingHealth
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.payloads import (
    AvoidanceView,
    KeepInPayload,
    LoopPeriod,
    Pose,
    RecordingStatus,
    Status,
    Telemetry,
    ThrustPayload,
    VideoMeta,
)
from usvdash.pipeline.avoidance import Avoidance, AvoidanceDecision, TargetFix
from usvdash.pipeline.avoidance.decision import FixSource
from usvdash.pipeline.avoidance.view import AvoidanceViews
from usvdash.pipeline.calibration import load_calibration
from usvdash.pipeline.encode import encode_jpeg, encode_video_message, pack_video_message
from usvdash.pipeline.guidance import Guidance, RangeFix
from usvdash.pipeline.nav import make_nav
from usvdash.pipeline.perception import Perceived, Perception
from usvdash.pipeline.proposal import propose_box
from usvdash.pipeline.rates import PeriodMeter, RateMeter
from usvdash.pipeline.sources import make_source
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.pipeline.track_quality import TrackQualityMonitor
from usvdash.pipeline.trackers import available as trackers_available
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.recording import FrameRecord, PeriodItem, Recorder
from usvdash.recording.recorder import Tap
from usvdash.types import Box, CameraIntrinsics, NavState, Setpoint
from usvdash.video.frame import FRAME_TOPIC, TrackerFrame
from usvdash.world import DeviceBackend, WorldBackend

log = logging.getLogger(__name__)

SIM = "sim"

MAX_CATCH_UP_S = 1.0
"""``serve`` on the simulator makes up at most this much late (simulated) time at once; a longer
stall is lost."""


def build_backend(settings: Settings, *, seed: int | None = None, render: bool = True) -> WorldBackend:
    """The world the settings describe: the simulator when any part is ``sim``, else devices.

    Raises:
        ConfigError: a hardware actuator with simulated navigation (unless
            ``control.bench_test_links``), or a calibration for the simulator's ideal camera.
    """
    p, c = settings.pipeline, settings.control
    if c.actuator != SIM and p.nav == SIM and not c.bench_test_links:
        raise ConfigError(
            f"control.actuator '{c.actuator}' with pipeline.nav 'sim' would steer real thrusters on"
            " simulated sensors; give a real navigation source, or set control.bench_test_links"
            " for a bench test of the links"
        )
    intrinsics: CameraIntrinsics | None = None
    if p.calibration:
        if p.source == SIM:
            raise ConfigError("pipeline.calibration is for a real camera; the simulator's is ideal")
        intrinsics = load_calibration(Path(p.calibration))
    frames = None
    if p.source != SIM:
        params = dict(p.source_params)
        if intrinsics is not None:
            params["intrinsics"] = intrinsics
        frames = make_source(p.source, **params)
    nav = make_nav(p.nav, **p.nav_params) if p.nav != SIM else None
    actuator = None
    if c.actuator != SIM:
        injected = {"vehicle": settings.vehicle} if "vehicle" in ACTUATORS.spec(c.actuator).injected else {}
        actuator = make_actuator(c.actuator, **c.actuator_params, **injected)
    if SIM in (p.source, p.nav, c.actuator):
        from usvdash.sim.backend import SimBackend

        return SimBackend(settings, seed=seed, render=render, frames=frames, nav=nav,
                          actuator=actuator)
    assert frames is not None and nav is not None and actuator is not None
    return DeviceBackend(frames, nav, actuator)


class LiveLoop:
    """The loop core and the operator's facade.

    Args:
        settings: all settings.
        sim_speed: the simulator's clock runs this many times faster than the wall clock
            (tests); ignored by real devices.
        bus: the telemetry bus (a new one by default).
        backend: the world (default: ``build_backend(settings)``).
        clock: the supervisor's clock (operator heartbeats, manual commands): the wall clock
            for ``serve``, the backend's clock for trials. Its events are stamped on the
            backend's clock either way.
        tracker: the tracker to start with (default: ``pipeline.tracker`` from the settings).
        publish: publish video and telemetry on the bus (a trial records its own series).
    """

    def __init__(
        self,
        settings: Settings,
        *,
        sim_speed: float = 1.0,
        bus: TelemetryBus | None = None,
        backend: WorldBackend | None = None,
        clock: Callable[[], float] = time.monotonic,
        tracker: SwitchableTracker | None = None,
        publish: bool = True,
    ) -> None:
        if not sim_speed > 0:
            raise ConfigError(f"sim_speed must be > 0, got {sim_speed}")
        self.settings = settings
        self.sim_speed = sim_speed
        self.publish = publish
        self.bus = bus or TelemetryBus()
        self.backend = backend or build_backend(settings)
        limits = settings.vehicle.thrusters
        # on the simulator, the scenario's keep-in area (``keep-in``) where the settings set none
        safety = (with_scenario_keep_in(settings, settings.sim.target) if self.simulated
                  else settings).safety
        self.supervisor = Supervisor.from_settings(
            safety, min_n=limits.min_n, max_n=limits.max_n, clock=clock,
            event_clock=self.backend.now_s,  # events on the loop's clock, like every recorded stamp
            vehicle=settings.vehicle,
        )
        pipe = settings.pipeline
        self.tracker = tracker or SwitchableTracker(pipe.tracker, **pipe.tracker_params)
        self.avoidance = Avoidance(pipe.avoidance) if pipe.avoidance.enabled else None
        self.perception = Perception(self.tracker, Guidance(pipe.guidance), range_fix=self._range_fix,
                                     detour_fix=self._detour_fix)
        self._avoidance_views = AvoidanceViews(pipe.avoidance.clearance_m)
        self._avoidance_decision: AvoidanceDecision | None = None
        self.control = ControlLoop(
            self._make_controller, settings.control.controller, Mixer.from_settings(limits),
            self.supervisor, self.backend.actuator,
        )
        self.camera_hz = RateMeter()
        self.loop_hz = RateMeter()
        self.loop_period = PeriodMeter()
        self._latest: Perceived | None = None
        self.track_quality = TrackQualityMonitor()
        self._latest_image: Any = None  # the newest frame's pixels (a clicked point's proposal)
        self._last_control: ControlOutput | None = None
        self._faults: dict[str, str] = {}
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.recorder: Recorder | None = None
        self._pick: Box | None = None  # the operator's pick, until a frame initialises the tracker

    def start_recording(self, kind: str, folder: Path | None = None, *, files: bool = True,
                        taps: Sequence[Tap] = (), blocking: bool = False) -> Recorder:
        """Record this loop to MCAP (``settings.recording``) until ``stop()``; returns the recorder.

        ``files=False`` writes no file, only feeds ``taps`` (the Foxglove live server).
        """
        if self.recorder is None:
            self.recorder = Recorder(
                self.settings.recording, kind=kind, now_s=self.backend.now_s, folder=folder,
                files=files, taps=taps, blocking=blocking,
                metadata={"settings": self.settings.model_dump_json(), "simulated": str(self.simulated)},
                status=self.status, events=self._events,
                jpeg_quality=self.settings.api.jpeg_quality,
                camera_height_m=self.settings.sim.camera.mount_height_m,
            )
        return self.recorder

    def _make_controller(self, name: str) -> Controller:
        if name not in available_controllers():
            raise UnknownNameError("controller", name, available_controllers())
        gains = self.settings.control.gains.get(name, {})
        v = self.settings.vehicle
        return make_controller(name, vehicle=v, thrusters=v.thrusters, **gains)

    # ------------------------------------------------------------------ one step of each
    def perceive_once(self) -> Perceived | None:
        """Process the newest frame, if there is one; None when none is new."""
        frame = self.backend.frames.read()
        if frame is None:
            return None
        stamp_s = self.backend.now_s()  # capture time on the loop's clock (frame age starts here)
        self._latest_image = frame.image
        shown_wall_s = time.time()  # glass-to-glass latency starts here
        self.camera_hz.tick(time.monotonic())
        nav = self.backend.nav.read(stamp_s)
        pick = self._pick
        jpeg = None
        rec = self.settings.recording
        if self.recorder is not None and rec.images and rec.track_recorded_frames:
            # the tracker sees the pixels the file keeps, so a replay reproduces its boxes
            jpeg = encode_jpeg(frame.image, self.settings.api.jpeg_quality)
            decoded = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
            if decoded is None:
                raise ValueError("the frame's own JPEG does not decode")
            frame = dataclasses.replace(frame, image=decoded)
        out = self.perception.step(frame, stamp_s, nav)
        if out.crashed is not None:
            self._faults["tracker"] = out.crashed
            self.supervisor.disarm(f"disarmed: {out.crashed}")
        elif out.verdict == "none":
            self._faults.pop("tracker", None)
        self._latest = out
        message = self._publish_frame(frame.image, out, shown_wall_s, jpeg) if self.publish else None
        init_box = None
        if pick is not None and out.track is not None and out.track.box == pick:
            init_box, self._pick = list(pick.as_tuple()), None
        if self.recorder is not None:
            keep = None if message is not None or jpeg or not rec.images else frame.image
            self.recorder.frame(self._frame_record(out, shown_wall_s, init_box), video_message=message,
                                jpeg=jpeg, image=keep)
        return out

    def control_once(self, dt_s: float) -> ControlOutput:
        """One control period on the backend's clock, then the world advances by ``dt_s``."""
        self.loop_hz.tick(time.monotonic())
        now_s = self.backend.now_s()
        latest = self._latest
        self.loop_period.tick(time.monotonic(), now_s - latest.stamp_s if latest is not None else None)
        try:
            nav: NavState | None = self.backend.nav.read(now_s)
        except Exception as exc:  # a broken driver gives no autonomy, not a dead loop
            log.exception("navigation read failed")
            nav = None
            self._faults["navigation"] = f"navigation: {exc}"
        else:
            self._faults.pop("navigation", None)
        latest = self._latest
        setpoint = latest.guidance.setpoint if latest is not None else None
        if self.avoidance is not None and nav is not None and nav.scan is not None:
            setpoint = self._avoid(nav, latest, setpoint, now_s)
        out = self.control.step(nav, setpoint, self.health(now_s, nav), dt_s)
        self._last_control = out
        self.backend.advance(out.thrust, dt_s)
        telemetry = self._telemetry(out, nav) if self.publish or self.recorder is not None else None
        if self.publish and telemetry is not None:
            self.bus.publish("telemetry", telemetry)
        if self.recorder is not None:
            self.recorder.period(PeriodItem(
                t_s=now_s, nav=nav, setpoint=setpoint,
                frame_t_s=latest.stamp_s if latest is not None else None,
                controller=self.control.controller_name, wrench=out.wrench, thrust=out.thrust,
                mode=out.decision.mode, reason=out.decision.reason, saturated=out.saturated,
                telemetry=telemetry))
        return out

    def _avoid(self, nav: NavState, latest: Perceived | None, setpoint: Setpoint | None,
               now_s: float) -> Setpoint | None:
        """Guidance's setpoint kept clear of the scan's returns; a failure holds, never crashes the loop."""
        assert self.avoidance is not None
        g = latest.guidance if latest is not None else None
        fix = (TargetFix(g.range_m, g.bearing_rad, _FIX_SOURCE.get(g.mode, "predicted"), latest.pick)
               if latest is not None and g is not None and g.bearing_rad is not None else None)
        try:
            decision = self.avoidance.update(nav, setpoint, fix, now_s)
        except Exception as exc:  # no avoidance means no autonomy: hold, report, keep the loop alive
            log.exception("avoidance failed; holding")
            self._faults["avoidance"] = f"avoidance: {exc}"
            return None
        self._faults.pop("avoidance", None)
        self._avoidance_decision = decision
        return decision.setpoint

    def _range_fix(self) -> RangeFix | None:
        return self.avoidance.target_range_fix if self.avoidance is not None else None

    def _detour_fix(self) -> RangeFix | None:
        return self.avoidance.detour_fix if self.avoidance is not None else None

    @property
    def avoidance_decision(self) -> AvoidanceDecision | None:
        """The newest avoidance decision (None before the first scan, or with avoidance off)."""
        return self._avoidance_decision

    @property
    def setpoint(self) -> Setpoint | None:
        """What guidance asks for now (from the newest frame)."""
        latest = self._latest
        return latest.guidance.setpoint if latest is not None else None

    def health(self, now_s: float, nav: NavState | None = None) -> TrackingHealth:
        """The tracking health the supervisor gates on, aged to ``now_s``."""
        p = self._latest
        if p is None:
            return TrackingHealth("none", None, 0.0, 0, self.camera_hz.hz)
        age = max(0.0, now_s - p.stamp_s)
        lost_for = p.lost_for_s + age if p.verdict == "lost" else 0.0
        return TrackingHealth(p.verdict, age, lost_for, p.confirmed_frames, self.camera_hz.hz,
                              range_tracked=p.guidance.ranged, detouring=p.guidance.detoured,
                              target_xy_m=target_estimate_m(nav, p))

    # ------------------------------------------------------------------ threads (serve)
    def start(self) -> None:
        for name, target in (("perception", self._perception_thread),
                             ("control", self._control_thread)):
            t = threading.Thread(target=target, name=f"usvdash-{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def stop(self, timeout_s: float | None = None) -> None:
        """Zero thrust, stop the threads and finish the recording (within about ``timeout_s``).

        Thrust is zeroed first and again after the threads' join (a period in flight may have sent
        one more command). With ``timeout_s`` (``serve``'s stop) a thread still busy after its share
        is left behind (daemon); without it the joins and the recording's drain wait longer.
        """
        self.backend.actuator.stop()
        self._stop.set()
        budget_s = 12.0 if timeout_s is None else timeout_s
        deadline_s = time.monotonic() + budget_s
        for t in self._threads:
            t.join(timeout=max(0.0, deadline_s - 0.4 * budget_s - time.monotonic()))
        self.backend.close()
        if self.recorder is not None:
            self.recorder.close(timeout_s=max(0.2, deadline_s - time.monotonic()))

    def _perception_thread(self) -> None:
        while not self._stop.is_set():
            try:
                if self.perceive_once() is not None:
                    continue
            except Exception as exc:  # never let perception die silently
                log.exception("perception step failed")
                self._faults["perception"] = f"perception: {exc}"
            if self.backend.frames.ended:
                self._faults["camera"] = "camera: the frame source ended"
                return
            self._stop.wait(0.002)

    def _control_thread(self) -> None:
        period_s = 1.0 / self.settings.control.rate_hz
        next_wall = time.monotonic()
        owed_s = 0.0  # simulated time the world is behind the wall clock (times sim_speed)
        while not self._stop.is_set():
            self._control_period(period_s)
            next_wall += period_s / self.sim_speed
            delay = next_wall - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
                continue
            next_wall = time.monotonic()  # fell behind: a real boat's thrusters get no burst
            if self.simulated:  # the simulator's periods are made up, back to back, as a trial
                # steps them, so its clock keeps up with the wall's (a replay lasts the run)
                owed_s = min(owed_s - delay * self.sim_speed, MAX_CATCH_UP_S)
                while owed_s >= period_s and not self._stop.is_set():
                    self._control_period(period_s)
                    owed_s -= period_s

    def _control_period(self, dt_s: float) -> None:
        try:
            self.control_once(dt_s)
        except Exception as exc:  # control_once does not raise; this is the last guard
            log.exception("control period failed; thrust stopped")
            self._faults["control"] = f"control: {exc}"
            self.backend.actuator.stop()

    # ------------------------------------------------------------------ the operator's commands
    def set_keep_in(self, client_id: str, keep_in: KeepInSettings) -> None:
        """Replace the keep-in area (only the lease holder; SupervisorError ``no_lease``)."""
        self.supervisor.set_keep_in(client_id, keep_in)
        self._record(client_id, "set_keep_in", keep_in.model_dump())

    def _steer(self, client_id: str, action: str) -> None:
        """Commands that steer or change the world: refused while another client holds the lease."""
        holder = self.supervisor.lease_holder
        if holder is not None and holder != client_id:
            self.supervisor.require_lease(client_id, action)

    def select_target(self, client_id: str, box: Box) -> None:
        self._steer(client_id, "pick the target")
        self._pick = box
        self.perception.select_target(box)
        self._record(client_id, "select_target", {"box": list(box.as_tuple())})

    def select_point(self, client_id: str, x_px: float, y_px: float, radius_px: float) -> Box:
        """Track what lies at a clicked pixel: a box proposed around it on the newest frame."""
        self._steer(client_id, "pick the target")
        image = self._latest_image
        if image is None:
            raise ConfigError("no frame yet to pick a point on")
        box = propose_box(image, x_px, y_px, radius_px)
        self.perception.select_target(box)
        return box

    def tracked_box(self) -> Box | None:
        """The tracker's box on the newest frame (None: no target, or no box this frame)."""
        latest = self._latest
        if latest is None or not self.perception.target_selected or latest.track is None:
            return None
        return latest.track.box

    def clear_target(self, client_id: str) -> None:
        self._steer(client_id, "clear the target")
        self.perception.clear_target()
        self.supervisor.disarm("disarmed: target cleared")
        self._record(client_id, "clear_target")

    def switch_tracker(self, client_id: str, name: str) -> None:
        self._steer(client_id, "switch the tracker")
        ready = trackers_available()
        if name not in ready:
            raise UnknownNameError("tracker", name, ready)
        if ready[name] is not None:
            raise ConfigError(f"tracker '{name}' is not ready: {ready[name]}")
        self.tracker.switch(name)
        self._record(client_id, "switch_tracker", {"tracker": name})

    def switch_controller(self, client_id: str, name: str) -> None:
        self._steer(client_id, "switch the controller")
        self.control.switch_controller(name)
        self._record(client_id, "switch_controller", {"controller": name})

    def arm(self, client_id: str) -> None:
        latest = self._latest
        verdict = latest.verdict if latest is not None else "none"
        self.supervisor.arm(client_id, target_selected=self.perception.target_selected,
                            verdict=verdict)
        self._record(client_id, "arm")

    def disarm(self, client_id: str) -> None:
        """An armed boat: only the lease holder while one holds it (the e-stop is open to all)."""
        self.supervisor.disarm(f"disarmed by '{client_id}'", client_id=client_id)
        self._record(client_id, "disarm")

    def estop(self, client_id: str | None) -> None:
        """Open to every operator; zeroes the thrusters now, not at the next period."""
        self.control.estop(client_id)
        self._record(client_id, "estop")

    def reset_estop(self, client_id: str, confirm: bool) -> None:
        self.supervisor.reset_estop(confirm, client_id)
        self._record(client_id, "reset_estop")

    def acquire_lease(self, client_id: str, take_over: bool = False) -> None:
        self.supervisor.acquire_lease(client_id, take_over)

    def release_lease(self, client_id: str) -> None:
        self.supervisor.release_lease(client_id)

    def heartbeat(self, client_id: str, sent_s: float | None = None) -> None:
        """``sent_s``: when the client sent it, on ``time.monotonic`` (None: now)."""
        self.supervisor.heartbeat(client_id, sent_s)

    def manual(self, client_id: str, surge: float, yaw: float, sent_s: float | None = None) -> None:
        self.supervisor.manual(client_id, surge, yaw, sent_s)
        self._record(client_id, "manual", {"surge": surge, "yaw": yaw})

    def control_link_opened(self, client_id: str) -> None:
        self.supervisor.link_opened(client_id)

    def control_link_closed(self, client_id: str) -> None:
        self.supervisor.link_closed(client_id)

    # ------------------------------------------------------------------ the simulator's controls
    @property
    def simulated(self) -> bool:
        return bool(self.backend.is_simulated)

    def _sim(self) -> Any:
        if not self.simulated:
            raise ConfigError("this world has no simulator (real devices)")
        return self.backend

    def environment(self) -> dict[str, Any]:
        return dict(self._sim().environment())

    def set_environment(self, client_id: str, **changes: Any) -> dict[str, Any]:
        self._steer(client_id, "change the sea")
        result = dict(self._sim().set_environment(**changes))
        self._record(client_id, "set_environment", result)
        return result

    def reset_world(self, client_id: str, seed: int | None = None) -> None:
        """Start the scenario again (optionally with another seed): disarmed, no target."""
        sim = self._sim()
        self._steer(client_id, "restart the world")
        self.perception.clear_target()
        self.supervisor.disarm("disarmed: scenario restarted")
        sim.reset(seed)
        self._latest = None
        if self.avoidance is not None:
            self.avoidance.reset()
            self._avoidance_decision = None
        self._record(client_id, "reset_world", {"seed": seed})

    def _record(self, client_id: str | None, command: str, data: dict[str, Any] | None = None) -> None:
        if self.recorder is not None:
            self.recorder.command(self.backend.now_s(), client_id, command, data)

    def truth(self) -> dict[str, Any]:
        return dict(self._sim().truth())

    # ------------------------------------------------------------------ what the API shows
    def frame_size(self) -> tuple[int, int] | None:
        """The size of the newest frame (picked boxes are in its pixels); None before one."""
        latest = self._latest
        return None if latest is None else latest.frame_size

    @property
    def faults(self) -> tuple[str, ...]:
        last = self._last_control
        control = last.faults if last is not None else ()
        return tuple(self._faults.values()) + control + tuple(
            f for f in (self.supervisor.fault,) if f)

    def status(self) -> dict[str, Any]:
        """The loop's state (``payloads.Status``) as JSON-ready values."""
        latest = self._latest
        sup = self.supervisor.snapshot()  # one consistent read of the supervisor
        thrust = self.control.last  # what was last sent (zeroed at once by an e-stop)
        faults = self.faults
        return Status(
            mode=sup.mode,
            armed=sup.armed,
            estop=sup.estopped,
            tracker=self.tracker.name,
            controller=self.control.controller_name,
            track_state=latest.verdict if latest is not None else "none",
            track_reason=latest.reason if latest is not None else None,
            target_selected=self.perception.target_selected,
            lease_holder=sup.lease_holder,
            link_age_s=None if sup.link_age_s is None else round(sup.link_age_s, 3),
            loop_hz=round(self.loop_hz.hz / self.sim_speed, 2),
            loop_period=LoopPeriod.model_validate(p) if (p := self.loop_period.summary()) else None,
            camera_hz=round(self.camera_hz.hz / self.sim_speed, 2),
            tracker_ms=round(latest.tracker_ms, 2) if latest is not None else 0.0,
            t_s=round(self.backend.now_s(), 3),
            thrust=ThrustPayload(left_n=thrust.left_n, right_n=thrust.right_n),
            reason=sup.reason,
            fault="; ".join(faults) if faults else None,
            holds=sup.holds,
            losses=sup.losses,
            simulated=self.simulated,
            sim_speed=self.sim_speed,
            events=self._events()[-20:],
            recording=self._recording_status(),
            keep_in=self._keep_in_payload(),
            chart=chart_info(self.settings, geo_source(self.backend.nav, self.simulated),
                             camera_hfov_rad=None if latest is None else latest.intrinsics.hfov_rad),
        ).model_dump()

    def _events(self) -> list[tuple[float, str]]:
        """The supervisor's events with the avoidance layer's, oldest first."""
        events = self.supervisor.events
        if self.avoidance is not None:
            events = sorted(events + self.avoidance.events, key=lambda e: e[0])
        return events

    def _recording_status(self) -> RecordingStatus | None:
        if self.recorder is None:
            return None
        r = self.recorder.stats()
        return RecordingStatus(path=r.path, files=r.files, messages=r.messages, bytes=r.bytes,
                               dropped=r.dropped_total, error=r.error)

    # ------------------------------------------------------------------ publishing
    def _frame_record(self, out: Perceived, shown_wall_s: float, init_box: list[float] | None) -> FrameRecord:
        track, g, k = out.track, out.guidance, out.intrinsics
        return FrameRecord(
            seq=out.seq, t_s=out.stamp_s, t_wall_s=shown_wall_s, width=k.width_px, height=k.height_px,
            fx_px=k.fx_px, fy_px=k.fy_px, cx_px=k.cx_px, cy_px=k.cy_px, tracker=self.tracker.name,
            box=list(track.box.as_tuple()) if track and track.box else None, init_box=init_box,
            score=None if track is None else _finite_or_none(track.score), track_state=out.verdict,
            track_reason=out.reason, tracker_ms=out.tracker_ms, range_m=g.range_m,
            pixel_error_px=list(g.pixel_error_px) if g.pixel_error_px else None,
            truth_box=list(out.truth_box.as_tuple()) if out.truth_box is not None else None,
            truth_visibility=out.truth_visibility,
        )

    def _publish_frame(self, image: Any, out: Perceived, shown_wall_s: float, jpeg: bytes | None) -> bytes:
        track, g = out.track, out.guidance
        width, height = out.frame_size
        quality = self.track_quality.judge(track, (height, width), out.verdict, out.reason)
        meta = VideoMeta(
            seq=out.seq,
            t_wall_s=shown_wall_s,
            t_s=out.stamp_s,
            width=width,
            height=height,
            box=list(track.box.as_tuple()) if track and track.box else None,
            track_state=out.verdict,
            track_reason=out.reason,
            track_quality=quality.state,
            track_quality_reason=quality.reason,
            score=None if track is None else _finite_or_none(track.score),
            range_m=g.range_m,
            pixel_error_px=list(g.pixel_error_px) if g.pixel_error_px else None,
        ).model_dump()
        message = (pack_video_message(jpeg, meta) if jpeg is not None
                   else encode_video_message(image, meta, self.settings.api.jpeg_quality))
        self.bus.publish("video", message)
        self.bus.publish("frame_meta", meta)
        self.bus.publish(FRAME_TOPIC, TrackerFrame(out.seq, shown_wall_s, image))  # H.264 encoders' input
        return message

    def _telemetry(self, out: ControlOutput, nav: NavState | None) -> dict[str, Any]:
        latest = self._latest
        g = latest.guidance if latest is not None else None
        av = self._avoidance_decision
        poses = self._sim().poses() if self.simulated else None
        usv = poses["usv"] if poses else (
            {"x_m": nav.x_m, "y_m": nav.y_m or 0.0, "psi_rad": nav.psi_rad, "u_m_s": nav.u_m_s}
            if nav is not None and nav.x_m is not None else None)
        telemetry = Telemetry(
            t_s=self.backend.now_s(),
            mode=out.decision.mode,
            frame_t_s=latest.stamp_s if latest is not None else None,
            pixel_error_x_px=g.pixel_error_px[0] if g and g.pixel_error_px else None,
            heading_error_rad=g.heading_error_rad if g else None,
            range_m=g.range_m if g else None,
            range_error_m=g.range_error_m if g else None,
            thrust_left_n=out.thrust.left_n,
            thrust_right_n=out.thrust.right_n,
            usv=Pose(**usv) if usv else None,
            target=Pose(**poses["target"]) if poses else None,
            avoidance=self._avoidance_view(nav),
            avoidance_active=bool(av and av.active),
            avoidance_blocked=bool(av and av.blocked),
            avoidance_rule=av.rule if av else None,
            nearest_m=av.nearest_m if av else None,
            target_estimate_m=target_estimate_m(nav, latest),
            target_uncertainty=target_uncertainty(nav, g) if latest is not None and latest.verdict != "none" else None,
            usv_latlon_deg=geo.latlon_deg() if (geo := geo_source(self.backend.nav, self.simulated)) else None,
        ).model_dump()
        return telemetry


    def _keep_in_payload(self) -> KeepInPayload | None:
        area, start = self.supervisor.keep_in
        if not area.active:
            return None
        return KeepInPayload(rings_m=[list(r) for r in area.rings], max_distance_m=area.max_distance_m,
                             start_m=start, margin_m=area.margin_m)

    def _avoidance_view(self, nav: NavState | None) -> AvoidanceView | None:
        av = self._avoidance_decision
        if av is None or nav is None or self.avoidance is None:
            return None
        # guidance's setpoint before avoidance changed it: the page shows both
        return self._avoidance_views.view(av, nav, self.setpoint, self.avoidance.own_xy_m)


_FIX_SOURCE: dict[str, FixSource] = {"track": "camera", "range": "range"}
"""Guidance's mode -> where its fix of the target comes from (coast and search: predicted)."""


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


__all__ = ["LiveLoop", "build_backend"]


def target_estimate_m(nav: NavState | None, p: Perceived | None) -> tuple[float, float] | None:
    """The target's estimated position (local frame, m) from guidance's range and bearing and the
    boat's position now; None without a position or a range."""
    g = p.guidance if p is not None else None
    if nav is None or nav.x_m is None or nav.y_m is None or g is None or g.range_m is None \
            or g.bearing_rad is None or p is None or p.verdict == "none":
        return None
    a = nav.psi_rad + g.bearing_rad
    x, y = nav.x_m + g.range_m * math.cos(a), nav.y_m + g.range_m * math.sin(a)
    return (x, y) if math.isfinite(x) and math.isfinite(y) else None
