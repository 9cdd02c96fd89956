"""The gate: a pure function from everything that matters to the thrust that may be sent.

No state and no clock: the ``Supervisor`` gathers the inputs once per control period, so every
rule is tested by building a ``GateInputs``. Rules, first match wins (docs/safety.md):

1. e-stop latched -> zero ("estop");
2. nobody holds the lease, the holder's control link is closed, or its heartbeat is older than
   ``heartbeat_timeout_s`` -> zero, manual or auto ("idle");
3. a live manual command -> the manual thrust ("manual");
4. not armed -> zero ("idle");
5. no target selected (verdict "none") -> zero ("idle");
5a. a keep-in area is set and the boat is outside it (or its position is unknown), or the path to
   where it would stop coasting leaves it, or a keep-in hold is latched and the target's estimate
   is not inside -> zero, hold ("hold", ``keep_in`` set: the supervisor latches a keep-in hold);
6. no frame behind the setpoint, or it is older than ``max_frame_age_s`` -> zero, stale ("stale");
7. verdict "lost" for more than ``coast_s``, unless the range sensor still tracks the target and
   it is lost for at most ``range_follow_s``, or the avoidance layer's way round an obstacle
   turned the camera off it and it is lost for at most ``detour_coast_s`` -> zero, hold ("hold");
8. a latched hold, until the verdict is "tracking" with ``confirmed_frames >= resume_frames``
   -> zero, hold ("hold");
9. verdict "lost" within ``coast_s`` (or ``detour_coast_s`` while detouring) -> the auto thrust:
   guidance coasts on the target filter ("coast");
10. verdict "lost", the range sensor tracking the target, within ``range_follow_s`` -> the auto
   thrust: guidance follows the range sensor's track back to the target ("range");
11. no auto thrust (no fresh setpoint, or a controller fault) -> zero ("auto");
12. otherwise the auto thrust ("auto").

Any thrust passed through is clipped per side to ``[min_n, max_n]``; a non-finite side gives
zero on BOTH sides, never one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.control.supervisor.health import TrackingHealth
from usvdash.control.supervisor.keep_in import KeepInView
from usvdash.types import GateMode, Thrust

Mode = GateMode


@dataclass(frozen=True)
class ThrustLimits:
    """Per-side thrust limits in newtons: ``min_n <= 0 < max_n``, both finite."""

    min_n: float = -25.0
    max_n: float = 50.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_n) and self.min_n <= 0):
            raise ValueError(f"thrust limit min_n must be a finite number <= 0, got {self.min_n!r}")
        if not (math.isfinite(self.max_n) and self.max_n > 0):
            raise ValueError(f"thrust limit max_n must be a finite number > 0, got {self.max_n!r}")


@dataclass(frozen=True)
class GateInputs:
    """Everything the gate decides on, for one control period.

    ``manual_thrust`` and ``auto_thrust`` are already mixed (per side, newtons); None when there
    is no live manual command / no fresh setpoint or a controller fault. ``heartbeat_age_s`` is
    None with no lease holder. ``holding`` is the supervisor's latched track hold.
    """

    estopped: bool
    armed: bool
    holder_present: bool
    holder_link_open: bool
    heartbeat_age_s: float | None
    manual_thrust: Thrust | None
    auto_thrust: Thrust | None
    health: TrackingHealth
    holding: bool = False
    heartbeat_timeout_s: float = 0.5
    coast_s: float = 2.0
    max_frame_age_s: float = 0.5
    resume_frames: int = 3
    range_follow_s: float = 0.0
    detour_coast_s: float = 0.0
    keep_in: KeepInView | None = None
    """The boat against the keep-in area; None: no area set."""


@dataclass(frozen=True)
class GateDecision:
    """The gate's answer: the thrust to send and why.

    ``reason`` is one sentence for the operator (empty when driving normally); ``hold`` asks the
    loop to latch (or keep) a track hold; ``stale`` says the frames behind the setpoint are too
    old; ``keep_in`` asks to latch (or keep) a keep-in hold.
    """

    thrust: Thrust
    mode: Mode
    reason: str = ""
    hold: bool = False
    stale: bool = False
    keep_in: bool = False


def frame_is_fresh(frame_age_s: float | None, max_frame_age_s: float) -> bool:
    """Whether a frame of this age may steer: known, finite, not negative, within the limit."""
    return (
        frame_age_s is not None
        and math.isfinite(frame_age_s)
        and 0.0 <= frame_age_s <= max_frame_age_s
    )


def clip_thrust(thrust: Thrust, limits: ThrustLimits) -> Thrust | None:
    """``thrust`` clipped per side, or None when either side is not a finite number."""
    try:
        left, right = float(thrust.left_n), float(thrust.right_n)
    except (AttributeError, TypeError, ValueError):
        return None
    if not (math.isfinite(left) and math.isfinite(right)):
        return None
    lo, hi = limits.min_n, limits.max_n
    return Thrust(min(max(left, lo), hi), min(max(right, lo), hi))


_ZERO = Thrust.zero()


def _pass(thrust: Thrust, limits: ThrustLimits, mode: Mode, source: str, reason: str) -> GateDecision:
    clipped = clip_thrust(thrust, limits)
    if clipped is None:
        return GateDecision(_ZERO, mode, f"the {source} thrust is not finite: zero on both sides")
    return GateDecision(clipped, mode, reason)


def _keep_in(k: KeepInView) -> str | None:
    """Rule 5a's reason to hold, or None when the keep-in area lets autonomy drive."""
    if not k.position_known:
        return "keep-in: the boat's position is unknown, so the keep-in area cannot be checked: thrust zeroed"
    if not k.inside:
        return "keep-in: the boat is outside the keep-in area: drive it back inside by hand"
    if not k.stops_inside:
        return (f"keep-in: the boat would leave the keep-in area within its stopping distance"
                f" ({k.stop_distance_m:.1f} m and the margin): holding at zero thrust")
    if k.latched and k.target_inside is not True:
        where = "has no position estimate" if k.target_inside is None else "is outside the keep-in area"
        return f"keep-in: holding inside the edge while the target {where}; following resumes when it is back inside"
    return None


def gate(inputs: GateInputs, limits: ThrustLimits) -> GateDecision:
    """Decide the thrust that reaches the actuator (rules in the module docstring)."""
    i = inputs
    if i.estopped:
        return GateDecision(_ZERO, "estop", "the e-stop is latched: reset it to drive again")
    if not i.holder_present:
        return GateDecision(_ZERO, "idle", "nobody holds the control lease")
    if not i.holder_link_open:
        return GateDecision(_ZERO, "idle", "the lease holder's control link is closed")
    hb = i.heartbeat_age_s
    if hb is None or not math.isfinite(hb) or hb > i.heartbeat_timeout_s:
        shown = "unknown" if hb is None else f"{hb:.2f} s"
        return GateDecision(
            _ZERO,
            "idle",
            f"no heartbeat from the lease holder within {i.heartbeat_timeout_s} s"
            f" (link age {shown}): thrust zeroed",
        )
    if i.manual_thrust is not None:
        return _pass(i.manual_thrust, limits, "manual", "manual", "")
    if not i.armed:
        return GateDecision(_ZERO, "idle", "disarmed")
    health = i.health
    if health.verdict == "none":
        return GateDecision(_ZERO, "idle", "no target selected")
    if i.keep_in is not None:
        held = _keep_in(i.keep_in)
        if held is not None:
            return GateDecision(_ZERO, "hold", held, keep_in=True)
    if not frame_is_fresh(health.frame_age_s, i.max_frame_age_s):
        age = health.frame_age_s
        shown = "no camera frame behind the setpoint" if age is None else (
            f"the camera frame behind the setpoint is {age:.2f} s old"
        )
        return GateDecision(
            _ZERO, "stale", f"{shown} (limit {i.max_frame_age_s} s): thrust zeroed", stale=True
        )
    lost = health.verdict == "lost"
    coasting = lost and health.lost_for_s <= i.coast_s  # NaN counts as too long
    detour = lost and not coasting and health.detouring and health.lost_for_s <= i.detour_coast_s
    ranged = lost and health.range_tracked and health.lost_for_s <= i.range_follow_s
    if lost and not (coasting or detour or ranged):
        limit = (f"range-sensor limit {i.range_follow_s} s" if health.range_tracked
                 else f"detour limit {i.detour_coast_s} s" if health.detouring
                 else f"coast limit {i.coast_s} s")
        return GateDecision(
            _ZERO,
            "hold",
            f"target lost for {health.lost_for_s:.1f} s ({limit}):"
            " holding until the track is confirmed again",
            hold=True,
        )
    if i.holding and not (
        health.verdict == "tracking" and health.confirmed_frames >= i.resume_frames
    ):
        return GateDecision(
            _ZERO,
            "hold",
            f"holding: waiting for {i.resume_frames} confirmed frames of the track"
            f" (verdict '{health.verdict}', {health.confirmed_frames} confirmed)",
            hold=True,
        )
    if lost:
        mode: Mode = "range" if ranged and not coasting else "coast"
        if coasting:
            reason = f"target lost for {health.lost_for_s:.1f} s: coasting on the target filter (at most {i.coast_s} s)"
        elif mode == "range":
            reason = (f"target out of the camera's view for {health.lost_for_s:.1f} s: following its"
                      f" range-sensor track (at most {i.range_follow_s} s)")
        else:
            reason = (f"target out of the camera's view for {health.lost_for_s:.1f} s going round an obstacle:"
                      f" coasting on the target filter (at most {i.detour_coast_s} s)")
        if i.auto_thrust is None:
            return GateDecision(_ZERO, mode, reason)
        return _pass(i.auto_thrust, limits, mode, "auto", reason)
    if i.auto_thrust is None:
        return GateDecision(_ZERO, "auto", "no fresh setpoint from guidance and the controller")
    return _pass(i.auto_thrust, limits, "auto", "auto", "")
