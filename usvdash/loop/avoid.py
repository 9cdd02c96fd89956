"""Avoid: guidance's setpoint kept clear of the LiDAR scan's returns, once per control period.

Its other output goes the other way round the line only as a value: the target's range fix and
the detour fix (``fixes``) are read by the loop core and handed to perception with the next frame.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from usvdash.payloads import AvoidanceView
from usvdash.pipeline.avoidance import Avoidance, AvoidanceDecision, TargetFix
from usvdash.pipeline.avoidance.decision import FixSource
from usvdash.pipeline.avoidance.view import AvoidanceViews
from usvdash.pipeline.guidance import RangeFix
from usvdash.pipeline.perception import Perceived
from usvdash.types import NavState, Setpoint

log = logging.getLogger(__name__)

FIX_SOURCE: dict[str, FixSource] = {"track": "camera", "range": "range"}
"""Guidance's mode -> where its fix of the target comes from (coast and search: predicted)."""


@dataclass(frozen=True)
class RangeFixes:
    """What the range sensor knows of the target, for perception (None: nothing known)."""

    target: RangeFix | None = None
    """The target's cluster on the newest sweep, when its track is the target's."""
    detour: RangeFix | None = None
    """Where the target should be while the way round an obstacle has the camera off it."""


@dataclass(frozen=True)
class Avoided:
    """One period's setpoint after avoidance; ``fault`` when avoidance failed (the setpoint is then None: hold)."""

    setpoint: Setpoint | None
    decision: AvoidanceDecision | None
    ran: bool = False
    """Avoidance looked at a scan this period (without one the setpoint passes as it came)."""
    fault: str | None = None


class AvoidStage:
    """The avoidance layer in the line (``avoidance`` None: avoidance off, the setpoint passes)."""

    def __init__(self, avoidance: Avoidance | None, clearance_m: float) -> None:
        self.avoidance = avoidance
        self._views = AvoidanceViews(clearance_m)
        self.decision: AvoidanceDecision | None = None
        """The newest decision (None before the first scan, or with avoidance off)."""

    def fixes(self) -> RangeFixes:
        a = self.avoidance
        return RangeFixes() if a is None else RangeFixes(a.target_range_fix, a.detour_fix)

    def step(self, nav: NavState | None, latest: Perceived | None, setpoint: Setpoint | None,
             now_s: float) -> Avoided:
        """``setpoint`` kept clear of ``nav``'s scan; passed through without a scan or with avoidance off.

        A failure holds (setpoint None) and says why; it never raises into the loop.
        """
        if self.avoidance is None or nav is None or nav.scan is None:
            return Avoided(setpoint, self.decision)
        g = latest.guidance if latest is not None else None
        fix = (TargetFix(g.range_m, g.bearing_rad, FIX_SOURCE.get(g.mode, "predicted"), latest.pick)
               if latest is not None and g is not None and g.bearing_rad is not None else None)
        try:
            decision = self.avoidance.update(nav, setpoint, fix, now_s)
        except Exception as exc:  # no avoidance means no autonomy: hold, report, keep the loop alive
            log.exception("avoidance failed; holding")
            return Avoided(None, self.decision, True, f"avoidance: {exc}")
        self.decision = decision
        return Avoided(decision.setpoint, decision, True)

    def view(self, nav: NavState | None, desired: Setpoint | None) -> AvoidanceView | None:
        """What the page draws of the newest decision; ``desired``: guidance's setpoint before avoidance."""
        if self.decision is None or nav is None or self.avoidance is None:
            return None
        return self._views.view(self.decision, nav, desired, self.avoidance.own_xy_m)

    @property
    def events(self) -> list[tuple[float, str]]:
        return self.avoidance.events if self.avoidance is not None else []

    def reset(self) -> None:
        """Forget tracks and the decision (a restarted world)."""
        if self.avoidance is not None:
            self.avoidance.reset()
            self.decision = None
