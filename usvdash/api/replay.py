"""Replay routes: the timeline of ``usvdash replay`` (play, pause, speed, seek) and plot windows.

Served by every app; they answer 404 unless the app plays a recording.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Query
from pydantic import BaseModel, ConfigDict, Field

from usvdash.api.deps import LoopDep, Operator, Viewer

router = APIRouter(prefix="/api/replay")


class ReplayControl(BaseModel):
    """``PUT /api/replay``: any of play/pause, speed, a seek (seconds on the recording's timeline)."""

    model_config = ConfigDict(extra="forbid")
    playing: bool | None = None
    speed: float | None = Field(None, ge=0.05, le=20)
    seek_s: float | None = Field(None, ge=0, allow_inf_nan=False)


def _player(loop: Any) -> Any:
    if not getattr(loop, "is_replay", False):
        raise HTTPException(404, "replay: this server runs live, not a recording (start it with usvdash replay FILE)")
    return loop


@router.get("")
def replay_state(loop: LoopDep, who: Viewer) -> dict[str, Any]:
    state: dict[str, Any] = _player(loop).replay_state()
    return state


@router.put("")
def replay_control(body: ReplayControl, loop: LoopDep, who: Operator) -> dict[str, Any]:
    state: dict[str, Any] = _player(loop).replay_control(playing=body.playing, speed=body.speed,
                                                         seek_s=body.seek_s)
    return state


@router.get("/telemetry")
def replay_telemetry(loop: LoopDep, who: Viewer, t0_s: float = Query(ge=0), t1_s: float = Query(ge=0)
                     ) -> list[dict[str, Any]]:
    if t1_s < t0_s:
        raise HTTPException(422, f"t1_s ({t1_s}) must be >= t0_s ({t0_s})")
    window: list[dict[str, Any]] = _player(loop).telemetry_window(t0_s, t1_s)
    return window
