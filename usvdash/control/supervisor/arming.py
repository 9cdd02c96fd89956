"""Arming, disarming and the latched e-stop.

Arming is the operator's statement "drive on this target now", so it is refused unless every
precondition holds, checked in this order (``reason`` codes for the API):

1. ``estop``: the e-stop is latched;
2. ``no_lease``: the client does not hold the control lease;
3. ``no_heartbeat``: no heartbeat from it within ``heartbeat_timeout_s``;
4. ``no_target``: no target selected;
5. ``tracker_unhealthy``: the loss detector's verdict is not "tracking".

The e-stop is open to every operator, latches, and disarms; only a reset with ``confirm`` being
the boolean True clears it (from the lease holder while one holds it, checked by the facade), and
the boat stays disarmed. Not locked on its own: the facade calls
it under its lock.
"""

from __future__ import annotations

from usvdash.control.supervisor.errors import SupervisorError
from usvdash.control.supervisor.health import check_verdict
from usvdash.control.supervisor.lease import Lease


class Arming:
    """The armed flag and the e-stop latch."""

    def __init__(self) -> None:
        self.armed = False
        self.estopped = False

    def arm(
        self,
        client_id: str,
        *,
        lease: Lease,
        now_s: float,
        heartbeat_timeout_s: float,
        target_selected: bool,
        verdict: str,
    ) -> bool:
        """Arm, or raise SupervisorError with the first failed precondition (module docstring).

        Returns:
            True when this call armed the boat (False: it already was).
        """
        check_verdict(verdict)
        if self.estopped:
            raise SupervisorError("cannot arm: the e-stop is latched; reset it first", "estop")
        lease.require(client_id, "arm")
        age = lease.link_age_s(now_s)
        if age is None or age > heartbeat_timeout_s:
            shown = "none" if age is None else f"{age:.3f} s"
            raise SupervisorError(
                f"cannot arm: no heartbeat in the last {heartbeat_timeout_s} s (link age {shown})",
                "no_heartbeat",
            )
        if target_selected is not True:
            raise SupervisorError("cannot arm: no target selected", "no_target")
        if verdict != "tracking":
            raise SupervisorError(
                f"cannot arm: the tracker is not healthy (verdict '{verdict}', needs 'tracking')",
                "tracker_unhealthy",
            )
        was, self.armed = self.armed, True
        return not was

    def disarm(self) -> bool:
        """Back to no autonomous thrust; returns whether it was armed."""
        was, self.armed = self.armed, False
        return was

    def estop(self) -> bool:
        """Latch the e-stop and disarm; returns True when this call latched it."""
        self.armed = False
        was, self.estopped = self.estopped, True
        return not was

    def reset(self, confirm: object) -> bool:
        """Clear the latch, leaving the boat disarmed; returns whether it was latched. With no
        latch nothing changes (an armed boat stays armed: a reset is not a disarm).

        Raises:
            SupervisorError: ``no_confirm`` unless ``confirm is True`` (a strict boolean, so
                ``1`` or ``"yes"`` do not clear an e-stop).
        """
        check_confirm(confirm)
        if not self.estopped:
            return False
        self.estopped = False
        self.armed = False
        return True


def check_confirm(confirm: object) -> None:
    """Raise SupervisorError ``no_confirm`` unless ``confirm is True`` (the boolean)."""
    if confirm is not True:
        raise SupervisorError(
            f"reset needs confirm=true (the boolean) to clear the e-stop, got {confirm!r}",
            "no_confirm",
        )
