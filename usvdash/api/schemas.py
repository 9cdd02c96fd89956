"""Request and response models: one per direction, unknown fields refused, types strict.

Strict means no coercion: ``"yes"`` or ``1`` is not a bool, ``"0.5"`` is not a number, and
NaN/Infinity (or ``1e400``, which JSON parsing turns into infinity) are refused as numbers.
An int is still accepted where a float is expected.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from usvdash.api.names import check_display_name


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class LoginRequest(_In):
    token: str = Field(min_length=1, max_length=256)
    name: str | None = Field(None, max_length=40, description="shown to everyone as the control holder")

    @field_validator("name")
    @classmethod
    def _visible_name(cls, v: str | None) -> str | None:
        if v is None or not v.strip(" "):
            return None
        return check_display_name(v)  # visible, one script per word (usvdash/api/names.py)


class LoginResponse(BaseModel):
    role: Literal["viewer", "operator"]
    name: str | None = None


class SelectionRequest(_In):
    tracker: str | None = Field(None, max_length=64)
    controller: str | None = Field(None, max_length=64)


MIN_TARGET_AREA_FRACTION = 0.001
"""Drags under 0.1% of the frame are ignored (a click, not a pick). QGroundControl uses 1%, but a
2 m boat at 15-30 m covers only 0.1-0.4% of a 60-degree frame: a 1% box would be mostly sea."""


class TargetPointRequest(_In):
    """A click in normalized image coordinates (0..1, top-left origin), like TRACK_POINT."""

    x: float = Field(ge=0, le=1)
    y: float = Field(ge=0, le=1)
    radius: float = Field(0.08, gt=0, le=0.5, description="search radius, a fraction of the width")


class TargetRequest(_In):
    """A drag rectangle in normalized image coordinates (0..1, top-left origin)."""

    x0: float = Field(ge=0, le=1)
    y0: float = Field(ge=0, le=1)
    x1: float = Field(ge=0, le=1)
    y1: float = Field(ge=0, le=1)

    @model_validator(mode="after")
    def _big_enough(self) -> TargetRequest:
        area = abs(self.x1 - self.x0) * abs(self.y1 - self.y0)
        if area < MIN_TARGET_AREA_FRACTION:
            raise ValueError(
                f"target box covers {area * 100:.3f}% of the frame; it must cover at least "
                f"{MIN_TARGET_AREA_FRACTION * 100:g}%"
            )
        return self


class LeaseRequest(_In):
    take_over: bool = False


class ResetRequest(_In):
    confirm: bool = False


class WebRtcOfferRequest(_In):
    """The page's SDP offer, ICE candidates gathered (no trickle): POST /api/webrtc/offer."""

    sdp: str = Field(min_length=10, max_length=15000)
    type: Literal["offer"]


class WebRtcBitrateRequest(_In):
    """This viewer's encoder bit rate (bit/s): PUT /api/webrtc/{peer_id}/bitrate."""

    max_bitrate_bps: int = Field(ge=100_000, le=20_000_000)


class EnvironmentRequest(_In):
    sea_state: Literal["calm", "moderate", "rough"] | None = None
    wind_m_s: tuple[float, float] | None = None
    gust_sigma_m_s: float | None = Field(None, ge=0, le=10)
    visibility: Literal["clear", "haze", "fog", "dust"] | None = None
    visibility_m: float | None = Field(None, ge=1, le=100000)
    severity: float | None = Field(None, ge=0, le=10)

    @field_validator("wind_m_s", mode="before")
    @classmethod
    def _wind_pair(cls, v: object) -> object:
        return tuple(v) if isinstance(v, list) else v  # JSON has arrays, not tuples

    @field_validator("wind_m_s")
    @classmethod
    def _wind_finite(cls, v: tuple[float, float] | None) -> tuple[float, float] | None:
        if v is not None and not all(math.isfinite(c) and abs(c) <= 30 for c in v):
            raise ValueError("wind components must be finite and within +-30 m/s")
        return v


class SimResetRequest(_In):
    seed: int | None = Field(None, ge=0, le=2**31 - 1)


SENT_MS = Field(None, ge=0, le=1e13, description="the client's monotonic clock when it sent this, ms"
                " (the page's performance.now()): a message that waited in a buffer counts as old")


class ManualMessage(_In):
    type: Literal["manual"]
    surge: float = Field(ge=-1, le=1)
    yaw: float = Field(ge=-1, le=1)
    t_ms: float | None = SENT_MS


class HeartbeatMessage(_In):
    type: Literal["heartbeat"]
    t_ms: float | None = SENT_MS


class EstopMessage(_In):
    type: Literal["estop"]


class KeepInRequest(_In):
    """A new keep-in area: a GeoJSON Polygon in the local frame and/or a distance from the start
    point; both None clears it (docs/safety.md, "Keep-in area")."""

    area: dict[str, Any] | None = None
    max_distance_m: float | None = Field(None, gt=0, le=1e6)
    margin_m: float = Field(1.0, ge=0, le=1000)


class ErrorDetail(BaseModel):
    """Every error answer of the API: one sentence naming the field or the state at fault."""

    detail: str


ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorDetail, "description": text}
    for code, text in (
        (400, "Host header not a name of this server (api.allowed_hosts)"),
        (401, "no valid token or session"),
        (403, "operator role, this server's Origin (CSRF) or the control lease needed"),
        (409, "refused in the current state (e.g. arming with the e-stop latched)"),
        (413, "request body over api.max_body_bytes"),
        (422, "bad input: the field and the reason"),
        (429, "too many wrong tokens or requests (api.limits); see Retry-After"),
    )
}
"""The error codes every route may answer, each with ``{"detail": "..."}`` (docs/api.md)."""
