"""The supervisor facade: lease, teleop, arming and the gate behind one lock.

The API thread (operator commands) and the control thread (``step`` once per control period)
call it at once; every method takes the same lock, so a rule cannot be half applied. Time comes
from an injectable monotonic ``clock`` (the wall clock live, the simulator's clock in a trial,
a fake in tests). Events are stamped with ``event_clock``, the loop's clock (the backend's
``now_s``), so a recording holds them on the same timeline as frames and thrust; the operator's
timeouts stay on ``clock``, which a restarted simulator does not move back.
``step`` is where time-based rules run (docs/safety.md, "Supervisor rules"):

- heartbeat older than ``heartbeat_timeout_s`` -> zero thrust (in the gate), logged once;
- older than ``disarm_timeout_s`` -> disarm and release the lease;
- armed with stale frames for longer than ``stall_disarm_s`` -> disarm, fault kept until
  fresh frames arrive;
- a hold is latched when the gate asks for it and cleared on a confirmed re-acquisition.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from usvdash.config import KeepInSettings, SafetySettings, VehicleSettings
from usvdash.control.mixer import Mixer
from usvdash.control.supervisor.arming import Arming, check_confirm
from usvdash.control.supervisor.errors import SupervisorError
from usvdash.control.supervisor.events import EventLog
from usvdash.control.supervisor.gate import (
    GateDecision,
    GateInputs,
    Mode,
    ThrustLimits,
    clip_thrust,
    frame_is_fresh,
    gate,
)
from usvdash.control.supervisor.health import TrackingHealth, check_verdict
from usvdash.control.supervisor.keep_in import REACTION_S, KeepIn, KeepInArea, parse_polygon
from usvdash.control.supervisor.lease import Lease
from usvdash.control.supervisor.teleop import Teleop, check_axis
from usvdash.errors import ConfigError
from usvdash.types import NavState, Thrust

_ARMED_MODES = ("auto", "coast", "hold", "stale", "range")
"""Modes only an armed boat can be in."""


@dataclass(frozen=True)
class SupervisorStatus:
    """One consistent snapshot of the supervisor, for status messages and trial reports."""

    mode: Mode
    reason: str
    thrust: Thrust
    armed: bool
    estopped: bool
    holding: bool
    lease_holder: str | None
    holder_link_open: bool
    link_age_s: float | None
    fault: str | None
    holds: int
    losses: int


class Supervisor:
    """Decides, once per control period, the thrust that may reach the actuator.

    Args:
        safety: timeouts and track rules (validated settings).
        limits: per-side thrust limits every command is clipped to.
        clock: monotonic time in seconds, for heartbeats, manual commands and stalls.
        event_clock: the loop's clock in seconds, for the events' stamps (default: ``clock``).
        max_events: how many ``(t_s, text)`` events are kept.
        vehicle: the boat, for the keep-in area's coasting distance (default: the reference boat).
    """

    def __init__(
        self,
        safety: SafetySettings | None = None,
        limits: ThrustLimits | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        event_clock: Callable[[], float] | None = None,
        max_events: int = 200,
        vehicle: VehicleSettings | None = None,
    ) -> None:
        self.settings = SafetySettings.model_validate({}) if safety is None else safety
        self.limits = ThrustLimits() if limits is None else limits
        s = self.settings
        self._clock = clock
        self._event_clock = clock if event_clock is None else event_clock
        self._lock = threading.RLock()
        self._lease = Lease()
        self._teleop = Teleop(s.manual_timeout_s, s.manual_thrust_scale_n, self.limits.max_n)
        self._arming = Arming()
        self._log = EventLog(max_events)
        self._faults: dict[str, str] = {}
        self._holding = False
        self._hb_stale_logged = False
        self._stale_since_s: float | None = None
        self._verdict = "none"
        self._holds = 0
        self._losses = 0
        self._last = GateDecision(Thrust.zero(), "idle", "nobody holds the control lease")
        self._last_detour = False  # the last coast was through a detour (rule 9's longer limit)
        v = VehicleSettings() if vehicle is None else vehicle
        mass_kg = v.mass_kg + v.added_mass_surge_kg
        self._keep_in = KeepIn(_area(s.keep_in), mass_kg=mass_kg, drag_lin_n_s_m=v.surge_drag_lin_n_s_m,
                               drag_quad_n_s2_m2=v.surge_drag_quad_n_s2_m2,
                               accel_m_s2=2.0 * self.limits.max_n / mass_kg,
                               reaction_s=v.thrusters.lag_s + REACTION_S)

    @classmethod
    def from_settings(
        cls,
        safety: SafetySettings,
        min_n: float,
        max_n: float,
        clock: Callable[[], float] = time.monotonic,
        *,
        event_clock: Callable[[], float] | None = None,
        max_events: int = 200,
        vehicle: VehicleSettings | None = None,
    ) -> Supervisor:
        """A supervisor from the ``safety`` section and the thrusters' per-side limits.

        Raises:
            ConfigError: bad limits, or ``safety.manual_thrust_scale_n`` above ``max_n``.
        """
        try:
            return cls(safety, ThrustLimits(min_n, max_n), clock=clock, event_clock=event_clock,
                       max_events=max_events, vehicle=vehicle)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    # ------------------------------------------------------------------ lease and link
    def acquire_lease(self, client_id: str, take_over: bool = False) -> None:
        """Take the control lease (counts as a heartbeat); taking it over disarms.

        Raises:
            SupervisorError: ``lease_held`` when another holds it and ``take_over`` is not True.
        """
        with self._lock:
            now = self._clock()
            had_holder = self._lease.holder is not None
            previous = self._lease.acquire(client_id, take_over=take_over, now_s=now)
            self._hb_stale_logged = False
            if previous is not None:
                self._drop_drive()
                self._event(f"'{client_id}' took the lease over from '{previous}' (disarmed)")
            elif not had_holder:
                self._event(f"'{client_id}' took the control lease")

    def release_lease(self, client_id: str) -> bool:
        """Give the lease back and disarm; a non-holder changes nothing (returns False)."""
        with self._lock:
            if self._lease.holder != client_id:
                return False
            self._release(f"'{client_id}' released the control lease (disarmed)")
            return True

    def heartbeat(self, client_id: str, sent_s: float | None = None) -> bool:
        """A sign of life; only the holder's count. Returns whether it counted.

        Args:
            sent_s: when the client sent it, on this supervisor's clock (the API maps the
                client's own clock onto it, usvdash/api/link_clock.py); None: now. A heartbeat
                counts as of when it was sent, so heartbeats queued while the server was frozen
                arrive already old, and a frozen operator link is a stale one.
        """
        with self._lock:
            now = self._clock()
            counted = self._lease.heartbeat(client_id, now if sent_s is None else min(now, sent_s))
            if counted and self._hb_stale_logged:
                self._hb_stale_logged = False
                self._event("operator link restored")
            return counted

    def link_opened(self, client_id: str) -> None:
        """A control socket of ``client_id`` opened."""
        with self._lock:
            n = self._lease.link_opened(client_id)
            if n == 1 and client_id == self._lease.holder:
                self._event(f"control link of '{client_id}' opened")

    def link_closed(self, client_id: str) -> None:
        """A control socket closed. The holder's last one: manual cleared, and the next
        ``step`` gives zero thrust, manual or auto."""
        with self._lock:
            n = self._lease.link_closed(client_id)
            if n == 0 and client_id == self._lease.holder:
                self._teleop.clear()
                self._event(f"control link of '{client_id}' closed: thrust zeroed")

    def require_lease(self, client_id: str, action: str) -> None:
        """Refuse a steering request (target, selection, environment, reset, ...) from a
        client without the lease: SupervisorError ``no_lease``."""
        with self._lock:
            self._lease.require(client_id, action)

    # ------------------------------------------------------------------ commands
    def manual(self, client_id: str, surge: float, yaw: float, sent_s: float | None = None) -> None:
        """A teleop command, surge and yaw in -1..1 (positive yaw turns left); also a heartbeat.
        ``sent_s`` as for ``heartbeat``: a command older than ``manual_timeout_s`` when it
        arrives has expired already and is dropped.

        Raises:
            ValueError: surge or yaw not a finite number in -1..1 (names the field).
            SupervisorError: ``no_lease``, or ``estop`` while the e-stop is latched.
        """
        check_axis("surge", surge)
        check_axis("yaw", yaw)
        with self._lock:
            now = self._clock()
            t_s = now if sent_s is None else min(now, sent_s)
            self._lease.require(client_id, "drive manually")
            self.heartbeat(client_id, t_s)
            if self._arming.estopped:
                raise SupervisorError("the e-stop is latched; reset it before driving", "estop")
            if now - t_s > self._teleop.manual_timeout_s:
                return
            if self._teleop.set(surge, yaw, t_s):
                self._event(f"manual control by '{client_id}'")

    def arm(self, client_id: str, *, target_selected: bool, verdict: str) -> None:
        """Arm autonomy; refused with SupervisorError (reason in ``arming``) unless: no e-stop,
        the client holds the lease, its heartbeat is fresh, a target is selected, and the
        loss detector's verdict is "tracking"."""
        check_verdict(verdict)
        with self._lock:
            now = self._clock()
            if self._arming.arm(
                client_id,
                lease=self._lease,
                now_s=now,
                heartbeat_timeout_s=self.settings.heartbeat_timeout_s,
                target_selected=target_selected,
                verdict=verdict,
            ):
                self._holding = False
                self._stale_since_s = None
                self._event(f"armed by '{client_id}'")

    def disarm(self, why: str = "disarmed by an operator", *, client_id: str | None = None) -> None:
        """No autonomous thrust (a live manual command still drives).

        ``client_id`` None is the loop's own disarm (target cleared, tracker crashed): always
        applied. An operator's request names its ``client_id``: while someone holds the lease,
        only the holder may disarm an armed boat (anyone else has the e-stop); disarming a boat
        that is not armed changes nothing and is never refused.

        Raises:
            SupervisorError: ``no_lease``, the boat is armed and another operator holds the lease.
        """
        with self._lock:
            if client_id is not None and self._arming.armed:
                self._require_holder_if_held(client_id, "disarm the boat")
            self._disarm(why)

    def estop(self, client_id: str | None = None) -> None:
        """Latched emergency stop, from any operator: zero thrust, disarmed, manual cleared."""
        with self._lock:
            self._teleop.clear()
            self._holding = False
            self._stale_since_s = None
            if self._arming.estop():
                self._event(f"E-STOP by '{client_id}'" if client_id else "E-STOP")

    def reset_estop(self, confirm: bool, client_id: str | None = None) -> None:
        """Clear the e-stop only with ``confirm is True``; the boat stays disarmed. While someone
        holds the lease only the holder may reset (``client_id`` None: the loop itself, e.g. a
        replay). With no latch this changes nothing: it never disarms an armed boat.

        Raises:
            SupervisorError: ``no_confirm`` for anything but the boolean True; ``no_lease`` when
                another operator holds the lease.
        """
        with self._lock:
            check_confirm(confirm)
            if client_id is not None:
                self._require_holder_if_held(client_id, "reset the e-stop")
            if self._arming.reset(confirm):
                self._teleop.clear()
                who = f" by '{client_id}'" if client_id else ""
                self._event(f"e-stop reset{who} (disarmed)")

    def set_fault(self, source: str, text: str | None) -> None:
        """Set (``text``) or clear (None) a fault from ``source`` (e.g. "actuator"); the loop
        clears it when its cause clears. Shown in ``fault`` and logged on each change."""
        with self._lock:
            self._set_fault(source, text)

    def set_keep_in(self, client_id: str, keep_in: KeepInSettings) -> None:
        """Replace the keep-in area (an empty one clears it); only the lease holder may.

        Raises:
            SupervisorError: ``no_lease``.
        """
        with self._lock:
            self._lease.require(client_id, "change the keep-in area")
            self._keep_in.area = _area(keep_in)
            self._keep_in.latched = False
            self._event(f"keep-in area {'set' if self._keep_in.area.active else 'cleared'} by '{client_id}'")

    @property
    def keep_in(self) -> tuple[KeepInArea, tuple[float, float] | None]:
        """The keep-in area and the start point its ``max_distance_m`` counts from (None: no fix yet)."""
        with self._lock:
            return self._keep_in.area, self._keep_in.start_m

    # ------------------------------------------------------------------ the loop's side
    def step(self, auto_thrust: Thrust | None, health: TrackingHealth, mixer: Mixer,
             nav: NavState | None = None) -> GateDecision:
        """Apply the timeouts, run the gate, keep the hold latch; once per control period.

        Args:
            auto_thrust: the controller's mixed thrust; None with no fresh setpoint or a
                controller fault.
            health: the track's health this period.
            mixer: the one mixer; the manual command's wrench goes through it too.
            nav: the boat's navigation this period, for the keep-in area (None: position unknown).
        """
        with self._lock:
            now = self._clock()
            s = self.settings
            if self._teleop.expire(now):
                self._event("manual command expired")
            self._apply_link_timeouts(now)
            if self._arming.armed and health.verdict == "none":
                self._disarm("target cleared: disarmed")
            if health.verdict == "lost" and self._verdict != "lost":
                self._losses += 1
                if self._arming.armed:
                    self._event("target lost")
            self._verdict = health.verdict
            self._watch_frames(now, health)
            bad_auto = auto_thrust is not None and clip_thrust(auto_thrust, self.limits) is None
            self._set_fault(
                "controller",
                "the controller's thrust is not finite: zero on both sides" if bad_auto else None,
            )
            wrench = self._teleop.wrench(now)
            keep_in = self._keep_in.view(
                nav.x_m if nav else None, nav.y_m if nav else None, nav.psi_rad if nav else 0.0,
                nav.u_m_s if nav else 0.0, health.target_xy_m)
            decision = gate(
                GateInputs(
                    estopped=self._arming.estopped,
                    armed=self._arming.armed,
                    holder_present=self._lease.holder is not None,
                    holder_link_open=self._lease.holder_link_open,
                    heartbeat_age_s=self._lease.link_age_s(now),
                    manual_thrust=None if wrench is None else mixer.mix(wrench),
                    auto_thrust=auto_thrust,
                    health=health,
                    holding=self._holding,
                    heartbeat_timeout_s=s.heartbeat_timeout_s,
                    coast_s=s.coast_s,
                    max_frame_age_s=s.max_frame_age_s,
                    resume_frames=s.resume_frames,
                    range_follow_s=s.range_follow_s,
                    detour_coast_s=s.detour_coast_s,
                    keep_in=keep_in,
                ),
                self.limits,
            )
            if decision.hold and not self._holding:
                self._holding = True
                self._holds += 1
                self._event(f"hold started: {decision.reason}")
            elif self._holding and decision.mode == "auto":
                self._holding = False
                self._event(f"hold ended: track confirmed over {health.confirmed_frames} frames")
            if decision.keep_in != self._keep_in.latched:
                self._event(f"keep-in hold started: {decision.reason}" if decision.keep_in
                            else "keep-in hold ended")
            self._keep_in.latched = decision.keep_in
            detour = decision.mode == "coast" and health.detouring and health.lost_for_s > s.coast_s
            if decision.mode in ("coast", "range") and (self._last.mode != decision.mode
                                                        or detour != self._last_detour):
                self._event(f"{'coasting' if decision.mode == 'coast' else 'range sensor'}:"
                                 f" {decision.reason}")
            self._last, self._last_detour = decision, detour
            return decision

    # ------------------------------------------------------------------ state
    @property
    def mode(self) -> Mode:
        """The last step's mode, corrected at once for what changed since: "estop" when latched,
        "idle" when reset or disarmed (the next step would say so 20 ms later)."""
        with self._lock:
            if self._arming.estopped:
                return "estop"
            last = self._last.mode
            if last == "estop" or (not self._arming.armed and last in _ARMED_MODES):
                return "idle"
            return last

    @property
    def last_decision(self) -> GateDecision:
        with self._lock:
            return self._last

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._arming.armed

    @property
    def estopped(self) -> bool:
        with self._lock:
            return self._arming.estopped

    @property
    def holding(self) -> bool:
        """Whether a track hold is latched (zero thrust until a confirmed re-acquisition)."""
        with self._lock:
            return self._holding

    @property
    def lease_holder(self) -> str | None:
        with self._lock:
            return self._lease.holder

    @property
    def holder_link_open(self) -> bool:
        with self._lock:
            return self._lease.holder_link_open

    @property
    def link_age_s(self) -> float | None:
        """Seconds since the holder's last heartbeat; None with no holder."""
        with self._lock:
            return self._lease.link_age_s(self._clock())

    @property
    def fault(self) -> str | None:
        """The active faults joined by "; ", or None; each clears when its cause clears."""
        with self._lock:
            return "; ".join(self._faults.values()) or None

    @property
    def holds(self) -> int:
        """How many holds were latched (for trial reports)."""
        with self._lock:
            return self._holds

    @property
    def losses(self) -> int:
        """How many times the verdict became "lost" (for trial reports)."""
        with self._lock:
            return self._losses

    @property
    def events(self) -> list[tuple[float, str]]:
        """Recent ``(t_s, text)`` events, oldest first."""
        with self._lock:
            return self._log.items()

    @property
    def manual_thrust_scale_n(self) -> float:
        """Thrust per side for full manual surge, newtons; settable within (0, max_n]."""
        with self._lock:
            return self._teleop.scale_n

    @manual_thrust_scale_n.setter
    def manual_thrust_scale_n(self, value: float) -> None:
        with self._lock:
            self._teleop.scale_n = value

    def snapshot(self) -> SupervisorStatus:
        """All of the state above, read under one lock."""
        with self._lock:
            last = self._last
            return SupervisorStatus(
                mode=self.mode,
                reason=last.reason,
                thrust=last.thrust,
                armed=self._arming.armed,
                estopped=self._arming.estopped,
                holding=self._holding,
                lease_holder=self._lease.holder,
                holder_link_open=self._lease.holder_link_open,
                link_age_s=self._lease.link_age_s(self._clock()),
                fault=self.fault,
                holds=self._holds,
                losses=self._losses,
            )

    # ------------------------------------------------------------------ internals
    def _require_holder_if_held(self, client_id: str, action: str) -> None:
        """Refuse ``action`` from anyone but the holder while the lease is held (nobody holding
        it: any operator may)."""
        if self._lease.holder is not None:
            self._lease.require(client_id, action)

    def _apply_link_timeouts(self, now: float) -> None:
        s = self.settings
        age = self._lease.link_age_s(now)
        if age is None:
            return
        if age > s.disarm_timeout_s:
            self._release(f"no heartbeat for {s.disarm_timeout_s} s: disarmed, lease released")
        elif age > s.heartbeat_timeout_s and not self._hb_stale_logged:
            self._hb_stale_logged = True
            self._event(f"no heartbeat for {s.heartbeat_timeout_s} s: thrust zeroed")

    def _watch_frames(self, now: float, health: TrackingHealth) -> None:
        """Stale frames while armed: fault at once, disarm after ``stall_disarm_s``."""
        s = self.settings
        if health.verdict == "none" or frame_is_fresh(health.frame_age_s, s.max_frame_age_s):
            self._stale_since_s = None
            self._set_fault("frames", None)
            return
        if not self._arming.armed:
            return
        if self._stale_since_s is None:
            self._stale_since_s = now
            self._set_fault(
                "frames",
                f"camera frames are stale (older than {s.max_frame_age_s} s): thrust zeroed",
            )
        elif now - self._stale_since_s > s.stall_disarm_s:
            self._disarm(f"camera frames stale for more than {s.stall_disarm_s} s: disarmed")
            self._set_fault(
                "frames", f"camera frames stalled for more than {s.stall_disarm_s} s: disarmed"
            )

    def _set_fault(self, source: str, text: str | None) -> None:
        old = self._faults.get(source)
        if text is None:
            if old is not None:
                del self._faults[source]
                self._event(f"fault cleared ({source})")
        elif text != old:
            self._faults[source] = text
            self._event(f"fault ({source}): {text}")

    def _disarm(self, why: str) -> None:
        self._holding = False
        self._stale_since_s = None
        if self._arming.disarm():
            self._event(why)

    def _drop_drive(self) -> None:
        self._arming.disarm()
        self._teleop.clear()
        self._holding = False
        self._stale_since_s = None

    def _release(self, why: str) -> None:
        self._drop_drive()
        self._lease.drop()
        self._hb_stale_logged = False
        self._event(why)

    def _event(self, text: str) -> None:
        """Log ``text``, stamped on the loop's clock (``event_clock``), never on ``clock``."""
        self._log.add(self._event_clock(), text)


def _area(k: KeepInSettings) -> KeepInArea:
    rings = parse_polygon(k.area, "keep_in.area") if k.area is not None else ()
    return KeepInArea(rings, k.max_distance_m, k.margin_m)
