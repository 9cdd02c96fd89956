"""The loop on the wall clock (``usvdash serve``): perception and control in two threads.

They meet only in the core's latest-value slot, so a slow tracker or viewer never stalls the
thrusters' command stream. On the simulator a late control thread makes up the simulated time it
owes back to back (at most ``MAX_CATCH_UP_S``), as a trial steps it; a real boat's thrusters get no
burst.
"""

from __future__ import annotations

import logging
import threading
import time

from usvdash.loop.core import LoopCore

log = logging.getLogger(__name__)

MAX_CATCH_UP_S = 1.0
"""``serve`` on the simulator makes up at most this much late (simulated) time at once; a longer
stall is lost."""

IDLE_WAIT_S = 0.002
"""The perception thread's wait when no frame is new."""


class Pacer:
    """When the next control period is due on the wall clock, and how many late ones the simulator owes.

    A real boat that fell behind starts again from now (its thrusters get no burst); the simulator
    makes its late periods up back to back, at most ``MAX_CATCH_UP_S`` of them at once, so its clock
    keeps up with the wall's (a replay of the run lasts the run).
    """

    def __init__(self, period_s: float, sim_speed: float, simulated: bool, now_s: float) -> None:
        self.period_s, self.sim_speed, self.simulated = period_s, sim_speed, simulated
        self._next_s = now_s
        self._owed_s = 0.0  # simulated time the world is behind the wall clock (times sim_speed)

    def after_period(self, now_s: float) -> tuple[float, int]:
        """A period ended at ``now_s`` (wall): the seconds to wait, and the periods to make up first."""
        self._next_s += self.period_s / self.sim_speed
        delay_s = self._next_s - now_s
        if delay_s > 0:
            return delay_s, 0
        self._next_s = now_s
        if not self.simulated:
            return 0.0, 0
        self._owed_s = min(self._owed_s - delay_s * self.sim_speed, MAX_CATCH_UP_S)
        owed = 0
        while self._owed_s >= self.period_s:
            self._owed_s -= self.period_s
            owed += 1
        return 0.0, owed


class LoopThreads:
    """Starts and stops the two threads that run ``core`` at ``rate_hz`` (times ``sim_speed`` on the simulator)."""

    def __init__(self, core: LoopCore, *, rate_hz: float, sim_speed: float) -> None:
        self.core = core
        self.period_s = 1.0 / rate_hz
        self.sim_speed = sim_speed
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> None:
        for name, target in (("perception", self._perception), ("control", self._control)):
            t = threading.Thread(target=target, name=f"usvdash-{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def stop(self, deadline_s: float) -> None:
        """Tell both threads to stop and join them until ``deadline_s`` (``time.monotonic``); a thread
        still busy then is left behind (daemon)."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=max(0.0, deadline_s - time.monotonic()))

    def _perception(self) -> None:
        core = self.core
        while not self._stop.is_set():
            try:
                if core.perceive_once() is not None:
                    continue
            except Exception as exc:  # never let perception die silently
                log.exception("perception step failed")
                core.stage_faults["perception"] = f"perception: {exc}"
            if core.stages.backend.frames.ended:
                core.stage_faults["camera"] = "camera: the frame source ended"
                return
            self._stop.wait(IDLE_WAIT_S)

    def _control(self) -> None:
        pacer = Pacer(self.period_s, self.sim_speed, bool(self.core.stages.backend.is_simulated), time.monotonic())
        while not self._stop.is_set():
            self._period(self.period_s)
            wait_s, owed = pacer.after_period(time.monotonic())
            if wait_s > 0:
                self._stop.wait(wait_s)
                continue
            for _ in range(owed):  # the simulator's late periods, back to back, as a trial steps them
                if self._stop.is_set():
                    break
                self._period(self.period_s)

    def _period(self, dt_s: float) -> None:
        try:
            self.core.control_once(dt_s)
        except Exception as exc:  # control_once does not raise; this is the last guard
            log.exception("control period failed; thrust stopped")
            self.core.stage_faults["control"] = f"control: {exc}"
            self.core.stages.backend.actuator.stop()
