"""Status: the loop's state as the operator sees it (``payloads.Status``), from one read of each stage."""

from __future__ import annotations

from typing import Any

from usvdash.chart_view import chart_info, geo_source
from usvdash.config import Settings
from usvdash.control.supervisor import Supervisor
from usvdash.loop.core import LoopCore
from usvdash.payloads import KeepInPayload, LoopPeriod, RecordingStatus, Status, ThrustPayload
from usvdash.recording import Recorder


def loop_events(core: LoopCore) -> list[tuple[float, str]]:
    """The supervisor's events with the avoidance layer's, oldest first."""
    events = core.stages.supervisor.events
    avoid_events = core.stages.avoid.events
    return sorted(events + avoid_events, key=lambda e: e[0]) if avoid_events else events


def loop_status(core: LoopCore, settings: Settings, *, sim_speed: float, faults: tuple[str, ...]) -> dict[str, Any]:
    """The status as JSON-ready values; ``faults``: every fault now (a replay adds its own)."""
    st, latest = core.stages, core.latest
    sup = st.supervisor.snapshot()  # one consistent read of the supervisor
    thrust = st.control.last  # what was last sent (zeroed at once by an e-stop)
    simulated = bool(st.backend.is_simulated)
    return Status(
        mode=sup.mode,
        armed=sup.armed,
        estop=sup.estopped,
        tracker=st.perception.tracker.name,
        controller=st.control.controller_name,
        track_state=latest.verdict if latest is not None else "none",
        track_reason=latest.reason if latest is not None else None,
        target_selected=st.perception.target_selected,
        lease_holder=sup.lease_holder,
        link_age_s=None if sup.link_age_s is None else round(sup.link_age_s, 3),
        loop_hz=round(core.loop_hz.hz / sim_speed, 2),
        loop_period=LoopPeriod.model_validate(p) if (p := core.loop_period.summary()) else None,
        camera_hz=round(core.camera_hz.hz / sim_speed, 2),
        tracker_ms=round(latest.tracker_ms, 2) if latest is not None else 0.0,
        t_s=round(st.backend.now_s(), 3),
        thrust=ThrustPayload(left_n=thrust.left_n, right_n=thrust.right_n),
        reason=sup.reason,
        fault="; ".join(faults) if faults else None,
        holds=sup.holds,
        losses=sup.losses,
        simulated=simulated,
        sim_speed=sim_speed,
        events=loop_events(core)[-20:],
        recording=recording_status(core.recorder),
        keep_in=keep_in_payload(st.supervisor),
        chart=chart_info(settings, geo_source(st.backend.nav, simulated),
                         camera_hfov_rad=None if latest is None else latest.intrinsics.hfov_rad),
    ).model_dump()


def recording_status(recorder: Recorder | None) -> RecordingStatus | None:
    if recorder is None:
        return None
    r = recorder.stats()
    return RecordingStatus(path=r.path, files=r.files, messages=r.messages, bytes=r.bytes,
                           dropped=r.dropped_total, error=r.error)


def keep_in_payload(supervisor: Supervisor) -> KeepInPayload | None:
    area, start = supervisor.keep_in
    if not area.active:
        return None
    return KeepInPayload(rings_m=[list(r) for r in area.rings], max_distance_m=area.max_distance_m,
                         start_m=start, margin_m=area.margin_m)
