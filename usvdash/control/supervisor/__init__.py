"""The supervisor: the one place that decides what thrust reaches the actuator.

Small parts, one job each: ``lease`` (who holds control), ``teleop`` (the manual command, mixed
by the one ``Mixer``), ``arming`` (arm, disarm, latched e-stop), ``gate`` (a pure function of
its inputs), and ``Supervisor``, the thread-safe facade the API and the control loop call.
Rules: docs/safety.md, "Supervisor rules".
"""

from usvdash.control.supervisor.errors import SupervisorError
from usvdash.control.supervisor.gate import (
    GateDecision,
    GateInputs,
    Mode,
    ThrustLimits,
    frame_is_fresh,
    gate,
)
from usvdash.control.supervisor.health import NO_TARGET, TrackingHealth, Verdict
from usvdash.control.supervisor.supervisor import Supervisor, SupervisorStatus
from usvdash.control.supervisor.teleop import manual_wrench

__all__ = [
    "NO_TARGET",
    "GateDecision",
    "GateInputs",
    "Mode",
    "Supervisor",
    "SupervisorError",
    "SupervisorStatus",
    "ThrustLimits",
    "TrackingHealth",
    "Verdict",
    "frame_is_fresh",
    "gate",
    "manual_wrench",
]
