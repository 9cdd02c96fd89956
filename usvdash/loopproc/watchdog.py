"""The API's watch on the loop process: is it running, and does it still speak?

The loop process streams its status several times a second. ``LoopWatch`` turns what the API
side saw (the process's exit code, the time of the last message) into one fault sentence for the
status, or None. It only reports: the loop's own side keeps the boat safe without the API (no
operator heartbeat -> zero thrust, the supervisor's ``heartbeat_timeout_s``), and a loop that dies
leaves the actuators to their own timeouts (docs/safety.md, "The loop process").
"""

from __future__ import annotations

from dataclasses import dataclass

SILENT_S = 1.0
"""No message from a running loop process for this long: reported as not answering."""


@dataclass(frozen=True)
class LoopWatch:
    exit_code: int | None
    """None while the process runs."""
    last_message_s: float
    """``time.monotonic()`` of the loop's newest message."""

    def fault(self, now_s: float) -> str | None:
        if self.exit_code is not None:
            how = f"was killed by signal {-self.exit_code}" if self.exit_code < 0 else \
                f"exited with code {self.exit_code}"
            return (f"control loop: the loop process {how}; no thrust is commanded (the actuators' own"
                    " timeouts stop the boat); restart usvdash serve")
        silent_s = now_s - self.last_message_s
        if silent_s > SILENT_S:
            return f"control loop: the loop process has not answered for {silent_s:.1f} s"
        return None

    @property
    def dead(self) -> bool:
        return self.exit_code is not None


def overlay(status: dict[str, object], fault: str) -> dict[str, object]:
    """The last status the loop sent, with what the API knows added: the fault first, disarmed and
    no rates when the process is gone."""
    out = dict(status)
    out["fault"] = fault if not status.get("fault") else f"{fault}; {status['fault']}"
    return out


def dead_status(status: dict[str, object], fault: str) -> dict[str, object]:
    out = overlay(status, fault)
    out.update(armed=False, mode="idle", loop_hz=0.0, camera_hz=0.0, reason=fault,
               thrust={"left_n": 0.0, "right_n": 0.0})
    return out
