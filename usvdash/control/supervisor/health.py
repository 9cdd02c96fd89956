"""What the supervisor knows of the track: the loss detector's verdict and the frame's age.

The gate needs the age of the frame the current setpoint came from, counted from its CAPTURE
(not from when guidance finished): a hung tracker then shows as old frames, not as fresh
setpoints made from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

from usvdash.types import VERDICTS, Verdict


def check_verdict(verdict: object) -> Verdict:
    """``verdict`` itself, or ValueError naming the allowed values."""
    if verdict not in VERDICTS:
        raise ValueError(f"verdict must be one of: {', '.join(VERDICTS)}; got {verdict!r}")
    return cast(Verdict, verdict)


@dataclass(frozen=True)
class TrackingHealth:
    """One control period's view of the track, built by the loop from the perception slot.

    Attributes:
        verdict: the loss detector's verdict ("none" = no target selected).
        frame_age_s: now minus the capture time of the frame the current setpoint came from,
            in seconds; None when there is no such frame. A non-finite or negative age counts
            as stale (an unknown clock is not a fresh frame).
        lost_for_s: how long the verdict has been "lost", in seconds; 0 otherwise.
        confirmed_frames: consecutive good frames since the last loss or re-acquisition.
        camera_hz: the measured camera frame rate (for status and reports; 0 when unknown).
        range_tracked: while "lost", guidance follows the range sensor's track of the same boat
            (a detour turned the camera off it); the gate lets that drive for ``range_follow_s``.
        detouring: while "lost", the avoidance layer's way round a static obstacle (a pier between
            us and the target) turns the camera off the target; guidance coasts through it and the
            gate lets that drive for ``detour_coast_s``.
        target_xy_m: the target's estimated position in the local frame (x east, y north, m), from
            guidance's range and bearing; None without a range (the keep-in rule reads it).
    """

    verdict: Verdict = "none"
    frame_age_s: float | None = None
    lost_for_s: float = 0.0
    confirmed_frames: int = 0
    camera_hz: float = 0.0
    range_tracked: bool = False
    detouring: bool = False
    target_xy_m: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_verdict(self.verdict)
        n = self.confirmed_frames
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"TrackingHealth.confirmed_frames must be an int >= 0, got {n!r}")


NO_TARGET = TrackingHealth()
"""The health with no target selected."""
