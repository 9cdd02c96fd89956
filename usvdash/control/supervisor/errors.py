"""The one error the supervisor raises for a refused request."""

from __future__ import annotations


class SupervisorError(RuntimeError):
    """A request is refused because of the current state (the API answers 409, or 403 for
    ``no_lease``).

    ``reason`` is a short machine-readable code (``no_lease``, ``lease_held``, ``estop``,
    ``no_heartbeat``, ``no_target``, ``tracker_unhealthy``, ``no_confirm``); the message is one
    sentence for the operator.
    """

    def __init__(self, message: str, reason: str = "conflict") -> None:
        super().__init__(message)
        self.reason = reason
