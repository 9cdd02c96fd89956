"""The values the avoidance layer takes and gives (the shared interface of issue 17)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from usvdash.types import Setpoint

FixSource = Literal["camera", "predicted", "range"]
"""Where guidance's fix of the target comes from (``TargetFix.source``)."""

ColregRule = Literal["head-on", "crossing-give-way", "crossing-stand-on", "overtaking", "overtaken"]
"""COLREG rules 13-17 as seen from the USV: ``overtaking`` = we overtake, ``overtaken`` = we are."""

COLREG_RULES: tuple[ColregRule, ...] = (
    "head-on", "crossing-give-way", "crossing-stand-on", "overtaking", "overtaken")


@dataclass(frozen=True)
class TargetFix:
    """What guidance knows of the followed boat, body frame: range (None: unknown), bearing (> 0 left).

    ``source``: ``camera`` (the camera has the target), ``predicted`` (guidance coasts on its
    filter after a loss), ``range`` (guidance follows the range sensor's own track of the target).
    """

    range_m: float | None
    bearing_rad: float
    source: FixSource = "camera"
    pick: int = 0
    """Which operator pick the target is: a new pick forgets the old target's track."""


@dataclass(frozen=True)
class ObstacleTrack:
    """A confirmed track: world-frame (ENU, or odometry without a position fix) centre and velocity."""

    track_id: int
    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    radius_m: float
    moving: bool
    is_target: bool
    rule: ColregRule | None


@dataclass(frozen=True)
class AvoidanceDecision:
    """One control period's verdict.

    ``setpoint`` is what the controller gets (None = hold, as guidance said); ``active``: the follow
    setpoint was changed to keep clear; ``blocked``: no candidate keeps the clearance, the one that
    keeps the most is taken (stop or back off); ``rule``: the COLREG rule constraining us now;
    ``nearest_m``: closest return now, hull to return.
    """

    t_s: float
    setpoint: Setpoint | None
    active: bool
    blocked: bool
    rule: ColregRule | None
    nearest_m: float | None
    chosen_psi_rad: float | None
    tracks: tuple[ObstacleTrack, ...]
    reason: str | None
    detour_xy_m: tuple[tuple[float, float], ...] = ()
    """The planned way round an obstacle to the target, relative to the USV at the sweep, world
    axes (empty: the straight way is open)."""
