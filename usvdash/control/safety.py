"""Arming state, operator heartbeat (deadman), control lease and latched e-stop.

This is the one place that decides what thrust reaches the actuator (``Safety.gate``). The API,
the page and the live loop only *ask*; the rules live here so they hold whatever the front end
does (docs/safety.md, docs/api.md). Conventions follow ROS teleop and ArduPilot (REFERENCE.md 5):

- no heartbeat from the lease holder for ``heartbeat_timeout_s`` (0.5 s) -> zero thrust;
- none for ``disarm_timeout_s`` (5 s) -> disarm and release the lease (GCS failsafe);
- a manual command lives ``manual_timeout_s`` (0.5 s): the page sends it only while a key is held;
- the e-stop is latched, accepted from any operator, and wins over manual and auto;
  clearing it is a separate confirmed step that leaves the boat disarmed.

Time comes from an injectable ``clock`` (default ``time.monotonic``) so tests need no sleeps.
All methods are thread-safe: the API (event loop thread) and the control loop call them at once.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

from usvdash.types import Thrust

if TYPE_CHECKING:
    from usvdash.config import Settings

Mode = Literal["idle", "manual", "auto", "lost", "estop"]
"""idle: disarmed, no manual command; manual: a live operator command; auto: armed and tracking;
lost: armed but guidance reports the target lost (search/hold thrust still allowed);
estop: latched."""

ArmRefusal = Literal["estop", "no_lease", "no_heartbeat", "no_target", "tracker_unhealthy"]


class SafetyError(RuntimeError):
    """A safety request is refused because of the current state (the API answers 409).

    ``reason`` is a short machine-readable code; the message is one sentence for the operator.
    """

    def __init__(self, message: str, reason: str = "conflict") -> None:
        super().__init__(message)
        self.reason = reason


class Safety:
    """The safety supervisor between guidance/teleop and the actuator.

    Args:
        heartbeat_timeout_s: link age after which thrust is forced to zero.
        disarm_timeout_s: link age after which the boat disarms and the lease is released.
        manual_timeout_s: life of one manual command (deadman).
        clock: monotonic time source in seconds (inject a fake in tests).
        manual_thrust_scale_n: thrust per side for a full manual surge (surge = 1);
            default ``min(25, max_thrust_n)`` N, a gentle half of the simulated thrusters.
        min_thrust_n, max_thrust_n: per-side limits every gated command is clipped to.
        max_events: how many (t, text) events are kept for the UI log.
    """

    def __init__(
        self,
        heartbeat_timeout_s: float = 0.5,
        disarm_timeout_s: float = 5.0,
        manual_timeout_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
        *,
        manual_thrust_scale_n: float | None = None,
        min_thrust_n: float = -25.0,
        max_thrust_n: float = 50.0,
        max_events: int = 200,
    ) -> None:
        for field, value in (
            ("heartbeat_timeout_s", heartbeat_timeout_s),
            ("disarm_timeout_s", disarm_timeout_s),
            ("manual_timeout_s", manual_timeout_s),
            ("max_thrust_n", max_thrust_n),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"safety.{field} must be a finite number > 0, got {value!r}")
        if disarm_timeout_s < heartbeat_timeout_s:
            raise ValueError(
                f"safety.disarm_timeout_s must be >= heartbeat_timeout_s ({heartbeat_timeout_s}),"
                f" got {disarm_timeout_s!r}"
            )
        if not (math.isfinite(min_thrust_n) and min_thrust_n <= 0):
            raise ValueError(
                f"safety.min_thrust_n must be a finite number <= 0, got {min_thrust_n!r}"
            )
        self.heartbeat_timeout_s = float(heartbeat_timeout_s)
        self.disarm_timeout_s = float(disarm_timeout_s)
        self.manual_timeout_s = float(manual_timeout_s)
        self.min_thrust_n = float(min_thrust_n)
        self.max_thrust_n = float(max_thrust_n)
        self._clock = clock
        self._lock = threading.RLock()
        self._scale_n = 0.0
        self.manual_thrust_scale_n = (
            min(25.0, self.max_thrust_n) if manual_thrust_scale_n is None else manual_thrust_scale_n
        )
        self._holder: str | None = None
        self._last_heartbeat_s: float | None = None
        self._manual: tuple[float, float, float] | None = None  # (t_s, surge, yaw)
        self._armed = False
        self._estopped = False
        self._target_lost = False
        self._stale_logged = False
        self._last_thrust = Thrust.zero()
        self._events: deque[tuple[float, str]] = deque(maxlen=max_events)

    @classmethod
    def from_settings(
        cls, settings: Settings, clock: Callable[[], float] = time.monotonic
    ) -> Safety:
        """Timeouts from ``api`` (manual commands expire with the heartbeat), limits from
        ``sim.thrusters``."""
        limits = settings.sim.thrusters
        return cls(
            heartbeat_timeout_s=settings.api.heartbeat_timeout_s,
            disarm_timeout_s=settings.api.disarm_timeout_s,
            manual_timeout_s=settings.api.heartbeat_timeout_s,
            clock=clock,
            min_thrust_n=limits.min_n,
            max_thrust_n=limits.max_n,
        )

    # ------------------------------------------------------------------ settings
    @property
    def manual_thrust_scale_n(self) -> float:
        """Thrust per side for full manual surge; clipped to the per-side limits anyway."""
        return self._scale_n

    @manual_thrust_scale_n.setter
    def manual_thrust_scale_n(self, value: float) -> None:
        if not (math.isfinite(value) and 0 < value <= self.max_thrust_n):
            raise ValueError(
                f"safety.manual_thrust_scale_n must be in (0, {self.max_thrust_n}] N, got {value!r}"
            )
        self._scale_n = float(value)

    # ------------------------------------------------------------------ lease and link
    def acquire_lease(self, client_id: str, take_over: bool = False) -> None:
        """Take the control lease; taking it from another operator must be explicit.

        Acquiring counts as a heartbeat: the request itself shows the operator is there.
        """
        with self._lock:
            if self._holder not in (None, client_id):
                if not take_over:
                    raise SafetyError(
                        f"the control lease is held by '{self._holder}'; send take_over to take it",
                        "lease_held",
                    )
                self._log(f"'{client_id}' took the lease over from '{self._holder}'")
                self._drop_holder_state()
            elif self._holder is None:
                self._log(f"'{client_id}' took the control lease")
            self._holder = client_id
            self._last_heartbeat_s = self._clock()
            self._stale_logged = False

    def release_lease(self, client_id: str) -> bool:
        """Give the lease back; autonomy disarms, since nobody would be watching it.

        Idempotent: a client that does not hold the lease changes nothing (returns False).
        """
        with self._lock:
            if self._holder is None or self._holder != client_id:
                return False
            self._release(f"'{client_id}' released the control lease")
            return True

    @property
    def lease_holder(self) -> str | None:
        with self._lock:
            return self._holder

    def heartbeat(self, client_id: str) -> bool:
        """Record a sign of life; only the lease holder's count. Returns whether it counted."""
        with self._lock:
            if client_id != self._holder:
                return False
            self._last_heartbeat_s = self._clock()
            if self._stale_logged:
                self._log("operator link restored")
                self._stale_logged = False
            return True

    @property
    def link_age_s(self) -> float | None:
        """Seconds since the lease holder's last heartbeat; None with no holder."""
        with self._lock:
            if self._holder is None or self._last_heartbeat_s is None:
                return None
            return max(0.0, self._clock() - self._last_heartbeat_s)

    # ------------------------------------------------------------------ commands
    def manual(self, client_id: str, surge: float, yaw: float) -> None:
        """A teleop command, surge and yaw in -1..1 (positive yaw turns left); also a heartbeat.

        Raises:
            ValueError: surge or yaw outside -1..1 or not finite (names the field).
            SafetyError: the client does not hold the lease, or the e-stop is latched.
        """
        for field, value in (("surge", surge), ("yaw", yaw)):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"manual.{field} must be a number in -1..1, got {value!r}")
            if not (math.isfinite(value) and -1.0 <= value <= 1.0):
                raise ValueError(f"manual.{field} must be in -1..1, got {value!r}")
        with self._lock:
            self._require_holder(client_id, "drive manually")
            self._last_heartbeat_s = self._clock()
            if self._estopped:
                raise SafetyError("the e-stop is latched; reset it before driving", "estop")
            if self._manual is None:
                self._log(f"manual control by '{client_id}'")
            self._manual = (self._clock(), float(surge), float(yaw))

    def arm(self, client_id: str, *, target_selected: bool, tracker_healthy: bool) -> None:
        """Arm autonomy. Refused (SafetyError, ``reason`` one of ArmRefusal) unless all hold:
        no e-stop, the client holds the lease, its heartbeat is fresh, a target is selected,
        and the tracker is healthy."""
        with self._lock:
            if self._estopped:
                raise SafetyError("cannot arm: the e-stop is latched; reset it first", "estop")
            if client_id != self._holder:
                holder = f"'{self._holder}' holds it" if self._holder else "nobody holds it"
                raise SafetyError(
                    f"cannot arm: client '{client_id}' does not hold the control lease ({holder})",
                    "no_lease",
                )
            age = self.link_age_s
            if age is None or age > self.heartbeat_timeout_s:
                raise SafetyError(
                    f"cannot arm: no heartbeat in the last {self.heartbeat_timeout_s} s"
                    f" (link age {age if age is None else round(age, 3)} s)",
                    "no_heartbeat",
                )
            if not target_selected:
                raise SafetyError("cannot arm: no target selected", "no_target")
            if not tracker_healthy:
                raise SafetyError("cannot arm: the tracker is not healthy", "tracker_unhealthy")
            if not self._armed:
                self._armed = True
                self._log(f"armed by '{client_id}'")

    def disarm(self, why: str = "disarmed") -> None:
        """Back to idle: no autonomous thrust (a live manual command still drives)."""
        with self._lock:
            if self._armed:
                self._armed = False
                self._log(why)

    def estop(self, client_id: str | None = None) -> None:
        """Latched emergency stop: zero thrust, disarmed, manual cleared, until reset."""
        with self._lock:
            self._armed = False
            self._manual = None
            if not self._estopped:
                self._estopped = True
                self._log(f"E-STOP by '{client_id}'" if client_id else "E-STOP")

    def reset_estop(self, confirm: bool) -> None:
        """Clear the e-stop latch; only with ``confirm is True``. The boat stays disarmed."""
        with self._lock:
            if confirm is not True:
                raise SafetyError("reset needs confirm=true to clear the e-stop", "no_confirm")
            if self._estopped:
                self._estopped = False
                self._armed = False
                self._manual = None
                self._log("e-stop reset (disarmed)")

    def set_target_lost(self, lost: bool) -> None:
        """From guidance: while armed, a lost target shows as mode 'lost' (thrust still gated
        through, so guidance can search or hold)."""
        with self._lock:
            if bool(lost) != self._target_lost:
                self._target_lost = bool(lost)
                if self._armed:
                    self._log("target lost" if lost else "target reacquired")

    # ------------------------------------------------------------------ the loop's side
    def tick(self) -> None:
        """Apply the timeouts; the control loop calls this every period.

        ``gate`` checks link freshness itself too, so thrust stops at 0.5 s even between ticks.
        """
        with self._lock:
            now = self._clock()
            if self._manual is not None and now - self._manual[0] > self.manual_timeout_s:
                self._manual = None
                self._log("manual command expired")
            age = self.link_age_s
            if age is None:
                return
            if age > self.disarm_timeout_s:
                self._release(
                    f"no heartbeat for {self.disarm_timeout_s} s: disarmed, lease released"
                )
            elif age > self.heartbeat_timeout_s and not self._stale_logged:
                self._stale_logged = True
                self._log(f"no heartbeat for {self.heartbeat_timeout_s} s: thrust zeroed")

    def gate(self, auto_thrust: Thrust | None) -> Thrust:
        """Decide the thrust that reaches the actuator.

        Order: e-stop -> zero; a live manual command -> mixed manual thrust; armed with a fresh
        heartbeat -> ``auto_thrust``; otherwise zero. Manual mixing (positive yaw turns left):
        ``T_L = s (surge - yaw) / n``, ``T_R = s (surge + yaw) / n`` with
        ``n = max(1, |surge - yaw|, |surge + yaw|)`` so yaw authority is kept at full surge.
        The result is always finite and within [min_thrust_n, max_thrust_n] per side.
        """
        with self._lock:
            out = self._decide(auto_thrust)
            self._last_thrust = out
            return out

    @property
    def last_thrust(self) -> Thrust:
        """The last thrust ``gate`` returned (for status and telemetry)."""
        with self._lock:
            return self._last_thrust

    # ------------------------------------------------------------------ state
    @property
    def mode(self) -> Mode:
        with self._lock:
            if self._estopped:
                return "estop"
            if self._manual_live():
                return "manual"
            if self._armed:
                return "lost" if self._target_lost else "auto"
            return "idle"

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._armed

    @property
    def estopped(self) -> bool:
        with self._lock:
            return self._estopped

    @property
    def events(self) -> list[tuple[float, str]]:
        """Recent ``(t_s, text)`` events, oldest first, for the UI log."""
        with self._lock:
            return list(self._events)

    # ------------------------------------------------------------------ internals
    def _decide(self, auto_thrust: Thrust | None) -> Thrust:
        if self._estopped:
            return Thrust.zero()
        if self._manual_live():
            assert self._manual is not None
            _, surge, yaw = self._manual
            left, right = surge - yaw, surge + yaw
            norm = max(1.0, abs(left), abs(right))
            return self._clip(self._scale_n * left / norm, self._scale_n * right / norm)
        age = self.link_age_s
        if self._armed and age is not None and age <= self.heartbeat_timeout_s:
            if auto_thrust is None:
                return Thrust.zero()
            left = getattr(auto_thrust, "left_n", math.nan)
            return self._clip(left, getattr(auto_thrust, "right_n", math.nan))
        return Thrust.zero()

    def _clip(self, left_n: float, right_n: float) -> Thrust:
        try:
            left, right = float(left_n), float(right_n)
        except (TypeError, ValueError):
            return Thrust.zero()
        if not (math.isfinite(left) and math.isfinite(right)):
            return Thrust.zero()  # a broken command stops both sides, never one
        lo, hi = self.min_thrust_n, self.max_thrust_n
        return Thrust(min(max(left, lo), hi), min(max(right, lo), hi))

    def _manual_live(self) -> bool:
        return (
            self._manual is not None
            and self._holder is not None
            and self._clock() - self._manual[0] <= self.manual_timeout_s
        )

    def _require_holder(self, client_id: str, action: str) -> None:
        if client_id != self._holder:
            holder = f"'{self._holder}' holds it" if self._holder else "nobody holds it"
            raise SafetyError(
                f"client '{client_id}' cannot {action}: no control lease ({holder})", "no_lease"
            )

    def _drop_holder_state(self) -> None:
        self._armed = False
        self._manual = None

    def _release(self, why: str) -> None:
        self._drop_holder_state()
        self._holder = None
        self._last_heartbeat_s = None
        self._stale_logged = False
        self._log(why)

    def _log(self, text: str) -> None:
        self._events.append((self._clock(), text))
