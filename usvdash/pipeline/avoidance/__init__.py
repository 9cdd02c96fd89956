"""LiDAR obstacle avoidance with the COLREG rules, between guidance and the controller.

``Avoidance.update(nav, desired, target, t_s)`` turns the follow setpoint into one that keeps
``clearance_m`` from every return, vessel and the followed boat itself (docs/avoidance.md).
"""

from usvdash.pipeline.avoidance.decision import (
    COLREG_RULES,
    AvoidanceDecision,
    ColregRule,
    ObstacleTrack,
    TargetFix,
)
from usvdash.pipeline.avoidance.facade import Avoidance

__all__ = ["COLREG_RULES", "Avoidance", "AvoidanceDecision", "ColregRule", "ObstacleTrack", "TargetFix"]
