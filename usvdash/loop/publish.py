"""Publish: one frame's video message and record, one period's telemetry (``usvdash.payloads``).

The last stage of each line: it only reads the values the stages before it passed down.
"""

from __future__ import annotations

import math
from typing import Any

from usvdash.chart_view import target_uncertainty
from usvdash.control.loop import ControlOutput
from usvdash.loop.avoid import AvoidStage
from usvdash.loop.health import target_estimate_m
from usvdash.payloads import Pose, Telemetry, VideoMeta
from usvdash.pipeline.encode import encode_video_message, pack_video_message
from usvdash.pipeline.perception import Perceived
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.pipeline.track_quality import TrackQualityMonitor
from usvdash.recording import FrameRecord
from usvdash.types import NavState
from usvdash.video.frame import FRAME_TOPIC, TrackerFrame


def finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def box_list(p: Perceived) -> list[float] | None:
    track = p.track
    return list(track.box.as_tuple()) if track and track.box else None


class FramePublisher:
    """A perceived frame on the bus: the page's video message and metadata, the H.264 encoders' input."""

    def __init__(self, bus: TelemetryBus, jpeg_quality: int) -> None:
        self.bus = bus
        self.jpeg_quality = jpeg_quality
        self._quality = TrackQualityMonitor()
        self._pick = 0  # the operator's pick the monitor's previous box belongs to

    def publish(self, image: Any, out: Perceived, shown_wall_s: float, jpeg: bytes | None) -> bytes:
        """Publish ``out`` with its pixels; returns the packed video message (the recording keeps it)."""
        g = out.guidance
        width, height = out.frame_size
        if out.pick != self._pick:
            self._quality.new_pick()
            self._pick = out.pick
        quality = self._quality.judge(out.track, (height, width), out.verdict, out.reason)
        meta = VideoMeta(
            seq=out.seq, t_wall_s=shown_wall_s, t_s=out.stamp_s, width=width, height=height,
            box=box_list(out), track_state=out.verdict, track_reason=out.reason,
            track_quality=quality.state, track_quality_reason=quality.reason,
            score=None if out.track is None else finite_or_none(out.track.score),
            range_m=g.range_m, pixel_error_px=list(g.pixel_error_px) if g.pixel_error_px else None,
        ).model_dump()
        message = (pack_video_message(jpeg, meta) if jpeg is not None
                   else encode_video_message(image, meta, self.jpeg_quality))
        self.bus.publish("video", message)
        self.bus.publish("frame_meta", meta)
        self.bus.publish(FRAME_TOPIC, TrackerFrame(out.seq, shown_wall_s, image))  # H.264 encoders' input
        return message


def frame_record(out: Perceived, shown_wall_s: float, init_box: list[float] | None, tracker: str) -> FrameRecord:
    """What the recording keeps of one perceived frame."""
    g, k = out.guidance, out.intrinsics
    return FrameRecord(
        seq=out.seq, t_s=out.stamp_s, t_wall_s=shown_wall_s, width=k.width_px, height=k.height_px,
        fx_px=k.fx_px, fy_px=k.fy_px, cx_px=k.cx_px, cy_px=k.cy_px, tracker=tracker,
        box=box_list(out), init_box=init_box,
        score=None if out.track is None else finite_or_none(out.track.score), track_state=out.verdict,
        track_reason=out.reason, tracker_ms=out.tracker_ms, range_m=g.range_m,
        pixel_error_px=list(g.pixel_error_px) if g.pixel_error_px else None,
        truth_box=list(out.truth_box.as_tuple()) if out.truth_box is not None else None,
        truth_visibility=out.truth_visibility,
    )


def period_telemetry(now_s: float, out: ControlOutput, nav: NavState | None, latest: Perceived | None,
              avoid: AvoidStage, poses: dict[str, Any] | None,
              latlon_deg: tuple[float, float] | None) -> dict[str, Any]:
    """One period as the plots and the 3D view see it (``payloads.Telemetry``).

    ``poses``: the simulator's truth (``usv``, ``target``), None on real devices (the boat's pose
    is then the navigation's).
    """
    g = latest.guidance if latest is not None else None
    av = avoid.decision
    usv = poses["usv"] if poses else (
        {"x_m": nav.x_m, "y_m": nav.y_m or 0.0, "psi_rad": nav.psi_rad, "u_m_s": nav.u_m_s}
        if nav is not None and nav.x_m is not None else None)
    return Telemetry(
        t_s=now_s,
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
        avoidance=avoid.view(nav, g.setpoint if g is not None else None),
        avoidance_active=bool(av and av.active),
        avoidance_blocked=bool(av and av.blocked),
        avoidance_rule=av.rule if av else None,
        nearest_m=av.nearest_m if av else None,
        target_estimate_m=target_estimate_m(nav, latest),
        target_uncertainty=target_uncertainty(nav, g) if latest is not None and latest.verdict != "none" else None,
        usv_latlon_deg=latlon_deg,
    ).model_dump()
