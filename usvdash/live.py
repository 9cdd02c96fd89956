"""The composition root: ``build_backend`` picks the world (the simulator, or devices from the
registries); ``LiveLoop`` wires the stages (``usvdash.loop``) into one ``LoopCore`` with the
operator's commands in front. The API, the loop process, the trials and the re-runs build the loop
here and nowhere else: ``serve`` runs it in two threads on the wall clock, ``trial`` steps it on
the simulator's clock, so a trial runs the same supervisor and loss handling as the boat.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from usvdash.config import Settings, with_scenario_keep_in
from usvdash.control import Mixer, available_controllers, make_controller
from usvdash.control.actuators import make_actuator
from usvdash.control.actuators.registry import ACTUATORS
from usvdash.control.base import Controller
from usvdash.control.loop import ControlLoop, ControlOutput
from usvdash.control.supervisor import Supervisor
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.loop.avoid import AvoidStage
from usvdash.loop.commands import LoopCommands
from usvdash.loop.core import LoopCore, Stages
from usvdash.loop.sense import Sense
from usvdash.loop.status import loop_events, loop_status
from usvdash.loop.threads import LoopThreads
from usvdash.pipeline.avoidance import Avoidance, AvoidanceDecision
from usvdash.pipeline.calibration import load_calibration
from usvdash.pipeline.guidance import Guidance
from usvdash.pipeline.nav import make_nav
from usvdash.pipeline.perception import Perceived, Perception
from usvdash.pipeline.sources import make_source
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.recording import Recorder
from usvdash.recording.recorder import Tap
from usvdash.types import CameraIntrinsics, Setpoint
from usvdash.world import DeviceBackend, WorldBackend

SIM = "sim"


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


class LiveLoop(LoopCommands):
    """The wired loop: its core, the threads that run it for ``serve``, and the operator's commands.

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
        self.bus = bus or TelemetryBus()
        backend = backend or build_backend(settings)
        limits, pipe = settings.vehicle.thrusters, settings.pipeline
        # on the simulator, the scenario's keep-in area (``keep-in``) where the settings set none
        safety = (with_scenario_keep_in(settings, settings.sim.target) if backend.is_simulated
                  else settings).safety
        supervisor = Supervisor.from_settings(
            safety, min_n=limits.min_n, max_n=limits.max_n, clock=clock,
            event_clock=backend.now_s,  # events on the loop's clock, like every recorded stamp
            vehicle=settings.vehicle,
        )
        tracker = tracker or SwitchableTracker(pipe.tracker, **pipe.tracker_params)
        stages = Stages(
            backend=backend,
            sense=Sense(backend),
            perception=Perception(tracker, Guidance(pipe.guidance)),
            avoid=AvoidStage(Avoidance(pipe.avoidance) if pipe.avoidance.enabled else None,
                             pipe.avoidance.clearance_m),
            control=ControlLoop(self._make_controller, settings.control.controller,
                                Mixer.from_settings(limits), supervisor, backend.actuator),
            supervisor=supervisor,
        )
        super().__init__(LoopCore(stages, bus=self.bus, recording=settings.recording,
                                  jpeg_quality=settings.api.jpeg_quality, publish=publish))
        self._threads = LoopThreads(self.core, rate_hz=settings.control.rate_hz, sim_speed=sim_speed)

    def _make_controller(self, name: str) -> Controller:
        if name not in available_controllers():
            raise UnknownNameError("controller", name, available_controllers())
        gains = self.settings.control.gains.get(name, {})
        v = self.settings.vehicle
        return make_controller(name, vehicle=v, thrusters=v.thrusters, **gains)

    # ------------------------------------------------------------------ the wired parts
    @property
    def backend(self) -> WorldBackend:
        return self.core.stages.backend

    @property
    def supervisor(self) -> Supervisor:
        return self.core.stages.supervisor

    @property
    def perception(self) -> Perception:
        return self.core.stages.perception

    @property
    def tracker(self) -> SwitchableTracker:
        return self.core.stages.perception.tracker

    @property
    def control(self) -> ControlLoop:
        return self.core.stages.control

    @property
    def avoidance(self) -> Avoidance | None:
        return self.core.stages.avoid.avoidance

    @property
    def recorder(self) -> Recorder | None:
        return self.core.recorder

    @property
    def simulated(self) -> bool:
        return bool(self.backend.is_simulated)

    # ------------------------------------------------------------------ one step of each (trials, re-runs)
    def perceive_once(self) -> Perceived | None:
        """The newest frame through the perception line (``LoopCore.perceive_once``)."""
        return self.core.perceive_once()

    def control_once(self, dt_s: float) -> ControlOutput:
        """One control period, then the world advances (``LoopCore.control_once``)."""
        return self.core.control_once(dt_s)

    @property
    def setpoint(self) -> Setpoint | None:
        """What guidance asks for now (from the newest frame)."""
        return self.core.setpoint

    @property
    def avoidance_decision(self) -> AvoidanceDecision | None:
        """The newest avoidance decision (None before the first scan, or with avoidance off)."""
        return self.core.stages.avoid.decision

    # ------------------------------------------------------------------ serve
    def start(self) -> None:
        """Run the core in its two threads on the wall clock."""
        self._threads.start()

    def stop(self, timeout_s: float | None = None) -> None:
        """Zero thrust, stop the threads and finish the recording (within about ``timeout_s``).

        Thrust is zeroed first and again by the backend's close after the threads' join (a period
        in flight may have sent one more command). With ``timeout_s`` (``serve``'s stop) a thread
        still busy after its share is left behind (daemon); without it the joins and the
        recording's drain wait longer.
        """
        self.backend.actuator.stop()
        budget_s = 12.0 if timeout_s is None else timeout_s
        deadline_s = time.monotonic() + budget_s
        self._threads.stop(deadline_s - 0.4 * budget_s)
        self.backend.close()
        if self.recorder is not None:
            self.recorder.close(timeout_s=max(0.2, deadline_s - time.monotonic()))

    def start_recording(self, kind: str, folder: Path | None = None, *, files: bool = True,
                        taps: Sequence[Tap] = (), blocking: bool = False) -> Recorder:
        """Record this loop to MCAP (``settings.recording``) until ``stop()``; returns the recorder.

        ``files=False`` writes no file, only feeds ``taps`` (the Foxglove live server).
        """
        if self.core.recorder is None:
            self.core.recorder = Recorder(
                self.settings.recording, kind=kind, now_s=self.backend.now_s, folder=folder,
                files=files, taps=taps, blocking=blocking,
                metadata={"settings": self.settings.model_dump_json(), "simulated": str(self.simulated)},
                status=self.status, events=lambda: loop_events(self.core),
                jpeg_quality=self.settings.api.jpeg_quality,
                camera_height_m=self.settings.sim.camera.mount_height_m,
            )
        return self.core.recorder

    # ------------------------------------------------------------------ what the API shows
    @property
    def faults(self) -> tuple[str, ...]:
        return self.core.faults

    def status(self) -> dict[str, Any]:
        """The loop's state (``payloads.Status``) as JSON-ready values."""
        return loop_status(self.core, self.settings, sim_speed=self.sim_speed, faults=self.faults)


__all__ = ["LiveLoop", "build_backend"]
