"""The loop core: one camera frame's line of stages and one control period's, on the backend's clock.

``perceive_once`` and ``control_once`` are all a tick is; ``usvdash serve`` calls them from two
threads (``threads``), ``usvdash trial`` and the re-runs step them on the simulator's clock, so a
trial runs the same supervisor and loss handling as the boat. The two lines meet only in
``latest`` (the newest perceived frame, one reference replaced whole) and in the avoidance stage's
range fixes, read as values.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from usvdash.chart_view import geo_source
from usvdash.config import RecordingSettings
from usvdash.control.loop import ControlLoop, ControlOutput
from usvdash.control.supervisor import Supervisor, TrackingHealth
from usvdash.loop.avoid import AvoidStage
from usvdash.loop.health import tracking_health
from usvdash.loop.publish import FramePublisher, frame_record, period_telemetry
from usvdash.loop.sense import Sense, SensedFrame
from usvdash.pipeline.perception import Perceived, Perception
from usvdash.pipeline.rates import PeriodMeter, RateMeter
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.recording import PeriodItem, Recorder
from usvdash.types import Box, NavState, Setpoint
from usvdash.world import WorldBackend, simulator_of


@dataclass(frozen=True)
class Stages:
    """The stages the core runs, wired by the composition root (``usvdash.live``)."""

    backend: WorldBackend
    sense: Sense
    perception: Perception
    avoid: AvoidStage
    control: ControlLoop
    supervisor: Supervisor


class LoopCore:
    """Runs the stages; keeps the newest frame's result, the faults of its own stages and the meters.

    Args:
        stages: the wired stages.
        bus: where frames and telemetry are published (``publish=False``: nowhere; a trial keeps
            its own series).
        recording: what a recording keeps (its images, and whether the tracker sees those pixels).
        jpeg_quality: the video messages' JPEG quality.
        monotonic: the meters' clock (the wall clock's monotonic seconds).
    """

    def __init__(self, stages: Stages, *, bus: TelemetryBus, recording: RecordingSettings, jpeg_quality: int,
                 publish: bool = True, monotonic: Callable[[], float] = time.monotonic) -> None:
        self.stages = stages
        self.bus = bus
        self.publish = publish
        self._recording = recording
        self._jpeg_quality = jpeg_quality
        self._publisher = FramePublisher(bus, jpeg_quality) if publish else None
        self._monotonic = monotonic
        self.camera_hz, self.loop_hz, self.loop_period = RateMeter(), RateMeter(), PeriodMeter()
        self.recorder: Recorder | None = None
        self.latest: Perceived | None = None
        """The newest perceived frame (None before the first, and after a restart)."""
        self.latest_image: Any = None
        """The newest frame's pixels (a clicked point's box is proposed on them)."""
        self.last_control: ControlOutput | None = None
        self.stage_faults: dict[str, str] = {}
        """The stages' own faults by stage (tracker, navigation, avoidance; perception, camera,
        control from the threads); the control loop and the supervisor keep theirs."""
        self.pending_pick: Box | None = None
        """The operator's pick until a frame initialises the tracker on it (the recording's ``init_box``)."""

    # ------------------------------------------------------------------ one frame
    def perceive_once(self) -> Perceived | None:
        """Process the newest frame, if there is one; None when none is new."""
        st, rec, recorder = self.stages, self._recording, self.recorder
        recorded = self._jpeg_quality if recorder is not None and rec.images and rec.track_recorded_frames else None
        sensed = st.sense.frame(recorded_jpeg_quality=recorded)
        if sensed is None:
            return None
        self.latest_image = sensed.frame.image
        self.camera_hz.tick(self._monotonic())
        pick = self.pending_pick
        fixes = st.avoid.fixes()
        out = st.perception.step(sensed.frame, sensed.stamp_s, sensed.nav, range_fix=fixes.target,
                                 detour_fix=fixes.detour)
        if out.crashed is not None:
            self.stage_faults["tracker"] = out.crashed
            st.supervisor.disarm(f"disarmed: {out.crashed}")
        elif out.verdict == "none":
            self.stage_faults.pop("tracker", None)
        self.latest = out
        message = (self._publisher.publish(sensed.frame.image, out, sensed.shown_wall_s, sensed.jpeg)
                   if self._publisher is not None else None)
        init_box = None
        if pick is not None and out.track is not None and out.track.box == pick:
            init_box, self.pending_pick = list(pick.as_tuple()), None
        if recorder is not None:
            self._record_frame(recorder, sensed, out, message, init_box)
        return out

    def _record_frame(self, recorder: Recorder, sensed: SensedFrame, out: Perceived, message: bytes | None,
                      init_box: list[float] | None) -> None:
        keep = None if message is not None or sensed.jpeg or not self._recording.images else sensed.frame.image
        recorder.frame(frame_record(out, sensed.shown_wall_s, init_box, self.stages.perception.tracker.name),
                       video_message=message, jpeg=sensed.jpeg, image=keep)

    # ------------------------------------------------------------------ one control period
    def control_once(self, dt_s: float) -> ControlOutput:
        """One control period on the backend's clock, then the world advances by ``dt_s``. Never raises
        for a stage's fault (each is reported in ``stage_faults`` or the control loop's faults)."""
        st = self.stages
        self.loop_hz.tick(self._monotonic())
        sensed = st.sense.period()
        latest = self.latest
        self.loop_period.tick(self._monotonic(), sensed.now_s - latest.stamp_s if latest is not None else None)
        self._fault("navigation", sensed.fault)
        nav = sensed.nav
        setpoint = latest.guidance.setpoint if latest is not None else None
        avoided = st.avoid.step(nav, latest, setpoint, sensed.now_s)
        if avoided.ran:
            self._fault("avoidance", avoided.fault)
        setpoint = avoided.setpoint
        out = st.control.step(nav, setpoint, self.health(sensed.now_s, nav), dt_s)
        self.last_control = out
        st.backend.advance(out.thrust, dt_s)
        telemetry = self._telemetry(out, nav, latest) if self.publish or self.recorder is not None else None
        if self.publish and telemetry is not None:
            self.bus.publish("telemetry", telemetry)
        if self.recorder is not None:
            self.recorder.period(PeriodItem(
                t_s=sensed.now_s, nav=nav, setpoint=setpoint,
                frame_t_s=latest.stamp_s if latest is not None else None,
                controller=st.control.controller_name, wrench=out.wrench, thrust=out.thrust,
                mode=out.decision.mode, reason=out.decision.reason, saturated=out.saturated,
                telemetry=telemetry))
        return out

    def _telemetry(self, out: ControlOutput, nav: NavState | None, latest: Perceived | None) -> dict[str, Any]:
        backend = self.stages.backend  # after the world's step: its time and poses are the period's end
        sim = simulator_of(backend)
        geo = geo_source(backend.nav, sim is not None)
        return period_telemetry(backend.now_s(), out, nav, latest, self.stages.avoid,
                                sim.poses() if sim is not None else None, geo.latlon_deg() if geo else None)

    def _fault(self, stage: str, fault: str | None) -> None:
        if fault is None:
            self.stage_faults.pop(stage, None)
        else:
            self.stage_faults[stage] = fault

    # ------------------------------------------------------------------ what the line knows now
    def health(self, now_s: float, nav: NavState | None = None) -> TrackingHealth:
        """The tracking health the supervisor gates on, aged to ``now_s``."""
        return tracking_health(self.latest, now_s, nav, self.camera_hz.hz)

    @property
    def setpoint(self) -> Setpoint | None:
        """What guidance asks for now (from the newest frame)."""
        latest = self.latest
        return latest.guidance.setpoint if latest is not None else None

    @property
    def faults(self) -> tuple[str, ...]:
        """Every fault now: the stages', the control loop's, the supervisor's."""
        last = self.last_control
        control = last.faults if last is not None else ()
        fault = self.stages.supervisor.fault
        return (*self.stage_faults.values(), *control, *((fault,) if fault else ()))

    def restart(self) -> None:
        """Forget the newest frame and avoidance's tracks (the world was restarted)."""
        self.latest = None
        self.stages.avoid.reset()
