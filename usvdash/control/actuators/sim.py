"""The simulator's actuator: it only stores the command; the loop passes it to ``world.step``.

Keeping the world stepping in the loop (not here) means one owner of sim time, so the same
loop code drives the simulator and a real boat.
"""

from __future__ import annotations

import math
import threading
from typing import Any

from usvdash.types import Thrust


class SimActuator:
    """Holds the latest thrust for the simulated thrusters.

    Args:
        world: the simulator world (kept for reference; never stepped here). Optional.
    """

    def __init__(self, world: Any = None) -> None:
        self.world = world
        self._lock = threading.Lock()
        self._command = Thrust.zero()
        self.sends = 0

    def send(self, thrust: Thrust) -> None:
        """Store ``thrust``; a non-finite side zeroes both (the world never sees NaN)."""
        left, right = float(thrust.left_n), float(thrust.right_n)
        if not (math.isfinite(left) and math.isfinite(right)):
            thrust = Thrust.zero()
        with self._lock:
            self._command = thrust
            self.sends += 1

    def stop(self) -> None:
        with self._lock:
            self._command = Thrust.zero()

    def close(self) -> None:
        self.stop()

    @property
    def command(self) -> Thrust:
        """The thrust the world should apply on its next step."""
        with self._lock:
            return self._command
