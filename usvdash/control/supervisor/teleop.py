"""The manual command (deadman) and its wrench, so teleop goes through the one ``Mixer``.

Mapping, with ``s = manual_thrust_scale_n`` and positive yaw turning left (``T_R > T_L``):

    n = max(1, |surge - yaw|, |surge + yaw|)
    t1_n = 2 s surge / n,    t2_n = 2 s yaw / n

so the mixer's ``T_L = T1/2 - T2/2``, ``T_R = T1/2 + T2/2`` gives ``T_L = s (surge - yaw) / n``
and ``T_R = s (surge + yaw) / n``: full surge is ``s`` per side, and dividing by ``n`` keeps the
left/right ratio when a side would pass ``s``, so full surge plus full yaw still turns the boat
(``T_L = 0``, ``T_R = s``). Not locked on its own: the facade calls it under its lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.types import Wrench


@dataclass(frozen=True)
class ManualCommand:
    """One operator command: surge and yaw in -1..1, and when it arrived (seconds)."""

    surge: float
    yaw: float
    t_s: float


def _as_number(value: object) -> float:
    """``value`` as a float, NaN for anything that is not an int or float (bools included)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return math.nan
    return float(value)


def check_axis(field: str, value: object) -> float:
    """``value`` as a float in -1..1, or ValueError naming ``manual.<field>``."""
    number = _as_number(value)
    if not (math.isfinite(number) and -1.0 <= number <= 1.0):
        raise ValueError(f"manual.{field} must be a number in -1..1, got {value!r}")
    return number


def check_scale(value: object, max_n: float) -> float:
    """A manual thrust scale in (0, max_n] newtons, or ValueError naming the setting."""
    number = _as_number(value)
    if not (math.isfinite(number) and 0.0 < number <= max_n):
        raise ValueError(f"safety.manual_thrust_scale_n must be in (0, {max_n}] N, got {value!r}")
    return number


def manual_wrench(surge: float, yaw: float, scale_n: float) -> Wrench:
    """The wrench of a manual command (module docstring)."""
    norm = max(1.0, abs(surge - yaw), abs(surge + yaw))
    return Wrench(t1_n=2.0 * scale_n * surge / norm, t2_n=2.0 * scale_n * yaw / norm)


class Teleop:
    """The newest manual command, alive for ``manual_timeout_s`` after it arrived.

    The page sends commands only while a key or stick is held, so letting go, or losing the
    link, stops the boat within the timeout.

    Args:
        manual_timeout_s: life of one command, seconds.
        scale_n: thrust per side for full surge, newtons; None: ``min(25, max_n)``.
        max_n: the most forward thrust per side, the upper bound of ``scale_n``.
    """

    def __init__(self, manual_timeout_s: float, scale_n: float | None, max_n: float) -> None:
        if not (math.isfinite(manual_timeout_s) and manual_timeout_s > 0):
            raise ValueError(
                f"safety.manual_timeout_s must be a finite number > 0, got {manual_timeout_s!r}"
            )
        self.manual_timeout_s = float(manual_timeout_s)
        self._max_n = float(max_n)
        self._scale_n = check_scale(min(25.0, self._max_n) if scale_n is None else scale_n, max_n)
        self._command: ManualCommand | None = None

    @property
    def scale_n(self) -> float:
        return self._scale_n

    @scale_n.setter
    def scale_n(self, value: float) -> None:
        self._scale_n = check_scale(value, self._max_n)

    def set(self, surge: float, yaw: float, now_s: float) -> bool:
        """Store a validated command; returns True when it starts manual driving."""
        command = ManualCommand(check_axis("surge", surge), check_axis("yaw", yaw), now_s)
        started = self._command is None
        self._command = command
        return started

    def clear(self) -> bool:
        """Forget the command; returns whether there was one."""
        had, self._command = self._command is not None, None
        return had

    def live(self, now_s: float) -> ManualCommand | None:
        """The command if it is younger than ``manual_timeout_s``, else None."""
        cmd = self._command
        if cmd is None or now_s - cmd.t_s > self.manual_timeout_s:
            return None
        return cmd

    def expire(self, now_s: float) -> bool:
        """Drop an expired command; returns True when one just expired (for the event log)."""
        if self._command is not None and self.live(now_s) is None:
            self._command = None
            return True
        return False

    def wrench(self, now_s: float) -> Wrench | None:
        """The live command's wrench, or None."""
        cmd = self.live(now_s)
        return None if cmd is None else manual_wrench(cmd.surge, cmd.yaw, self._scale_n)
