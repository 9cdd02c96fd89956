"""The autopilot's mode and arming, kept where the supervisor wants them (COMMAND_ACK checked).

The control loop tells the actuator, once per period, what the supervisor decided
(``follow_supervisor(gate_mode, armed)``); this object turns that into the autopilot state it
wants and, from its own thread (the control loop never waits for a radio), sends
``MAV_CMD_DO_SET_MODE`` and ``MAV_CMD_COMPONENT_ARM_DISARM`` until the autopilot's heartbeat
shows it, each acknowledged within ``ack_timeout_s``:

| supervisor | autopilot |
|---|---|
| ``estop`` | HOLD, then disarmed |
| ``auto``, ``coast``, ``manual``, ``stale`` | ``drive_mode`` (GUIDED; MANUAL for RC overrides), armed |
| ``hold`` (a latched supervisor hold), ``idle`` (lost operator link, not armed) | HOLD |

A stale frame gives zero thrust at once (zero targets: the boat stops) but keeps the drive mode,
so a camera hiccup of a few frames does not cost two mode changes over a slow radio. For the same
reason ``idle`` (keys let go, a lost operator link) keeps the drive mode, with zero thrust, for
``idle_hold_s`` before HOLD: driving by hand is not a mode change at every key press and release.

While the autopilot is still starting (mode INITIALISING, ``MAV_STATE`` up to CALIBRATING) no
command goes out (Rover SITL crashes when asked to arm then). Until usvdash first drives
(autonomy armed or teleop), it leaves the autopilot's mode alone, so
starting the dashboard does not take a boat out of the hands of someone steering it by RC; the
e-stop acts at any time.

A refusal (``COMMAND_ACK`` other than ACCEPTED) or a missing acknowledgement becomes ``fault``
("autopilot refused GUIDED: MAV_RESULT_DENIED"), shown on the page; the same request is tried
again after ``retry_s``. The fault clears once the heartbeat shows what was asked. ArduPilot
gives the reasons for a refused arming only in ``STATUSTEXT`` ("PreArm: ...", "Arm: ..."): those
that came with the refusal, or in the last ``reasons_s``, are the fault's text
("waiting for the autopilot to arm: Arm: Gyros inconsistent (MAV_RESULT_FAILED)").
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

from usvdash.mavlink.link import CommandTimeout, MavlinkLink
from usvdash.mavlink.rover import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODES, is_armed, mode_name, starting

log = logging.getLogger(__name__)

DRIVING = ("auto", "coast", "manual", "stale", "range")
MAV_SEVERITY_WARNING = 4


@dataclass(frozen=True)
class Wanted:
    """The autopilot state the supervisor's decision asks for (None: leave it as it is)."""

    mode: str
    armed: bool | None


def wanted_for(gate_mode: str, drive_mode: str) -> Wanted:
    """The table above."""
    if gate_mode == "estop":
        return Wanted("HOLD", False)
    if gate_mode in DRIVING:
        return Wanted(drive_mode, True)
    return Wanted("HOLD", None)


class AutopilotModes:
    """Keeps the autopilot in the wanted mode and arming state.

    Args:
        link: the autopilot's link.
        drive_mode: the mode to drive in ("GUIDED" or "MANUAL").
        ack_timeout_s: how long to wait for each ``COMMAND_ACK``.
        retry_s: after a refusal or a timeout, wait this long before asking again.
        settle_s: after an accepted command, give the heartbeat this long to show it.
        idle_hold_s: ``idle`` after driving keeps the drive mode this long before HOLD.
        reasons_s: STATUSTEXT lines this recent explain a refusal.
    """

    def __init__(self, link: MavlinkLink, *, drive_mode: str = "GUIDED", ack_timeout_s: float = 1.5,
                 retry_s: float = 2.0, settle_s: float = 2.5, idle_hold_s: float = 2.0,
                 reasons_s: float = 5.0) -> None:
        self.link = link
        self.drive_mode = drive_mode
        self.ack_timeout_s, self.retry_s, self.settle_s = ack_timeout_s, retry_s, settle_s
        self.idle_hold_s, self.reasons_s = idle_hold_s, reasons_s
        self._gate_mode = "idle"
        self._last_drive_s = -1e9
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._fault: str | None = None
        self.engaged = False  # usvdash has driven once: from now on its HOLD is commanded too
        self._settled: dict[str, float] = {}  # "mode:GUIDED" / "armed:True" -> until (monotonic)
        self._blocked: dict[str, float] = {}  # the same keys, after a refusal -> retry at
        self.events: list[tuple[float, str]] = []
        self._thread = threading.Thread(target=self._run, name="mavlink-modes", daemon=True)
        self._thread.start()

    def follow(self, gate_mode: str) -> None:
        """What the supervisor decided this period (cheap: the thread does the talking)."""
        now = time.monotonic()
        with self._lock:
            if gate_mode in DRIVING:
                self._last_drive_s = now
            if gate_mode in DRIVING or gate_mode == "estop":
                self.engaged = True
            old = self._wanted_now(now)
            self._gate_mode = gate_mode
            changed = self._wanted_now(now) != old
        if changed:
            self._wake.set()

    def _wanted_now(self, now: float) -> Wanted:
        """The table above, with ``idle`` soon after driving kept in the drive mode."""
        if self._gate_mode == "idle" and now - self._last_drive_s < self.idle_hold_s:
            return Wanted(self.drive_mode, None)
        return wanted_for(self._gate_mode, self.drive_mode)

    @property
    def wanted(self) -> Wanted:
        with self._lock:
            return self._wanted_now(time.monotonic())

    @property
    def fault(self) -> str | None:
        with self._lock:
            return self._fault

    def not_ready(self) -> str | None:
        """Why thrust would go nowhere now: armed and ``drive_mode`` wanted, the heartbeat shows
        otherwise ("now HOLD, disarmed"); None when ready or nothing is wanted."""
        wanted = self.wanted
        hb = self.link.latest("HEARTBEAT")
        if wanted.armed is not True or hb is None:
            return None
        mode, armed = mode_name(hb[0].custom_mode), is_armed(hb[0].base_mode)
        if mode == wanted.mode and armed:
            return None
        return (f"thrust zero until the autopilot is armed in {wanted.mode}"
                f" (now {mode}, {'armed' if armed else 'disarmed'})")

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=3.0)

    # ------------------------------------------------------------------ the thread
    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(0.1)
            self._wake.clear()
            if self._stop.is_set():
                return
            try:
                self._reconcile()
            except Exception:  # never let the mode keeper die
                log.exception("autopilot mode keeping failed")

    def _reconcile(self) -> None:
        hb = self.link.latest("HEARTBEAT")
        if hb is None or time.monotonic() - hb[1] > 5.0:
            return  # no autopilot to talk to: the navigation source reports that
        msg = hb[0]
        mode, armed = mode_name(msg.custom_mode), is_armed(msg.base_mode)
        wanted = self.wanted
        with self._lock:
            if not self.engaged:
                return
        if starting(msg.custom_mode, msg.system_status):  # Rover SITL crashes on an arm command now
            self._set_fault(f"waiting for the autopilot to start ({mode})")
            return
        mav = self.link.mavlink
        if wanted.armed is False and armed:  # e-stop: disarm first, the mode can follow
            self._ask(f"armed:{False}", "disarm", mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        if mode != wanted.mode:
            self._ask(f"mode:{wanted.mode}", wanted.mode, mav.MAV_CMD_DO_SET_MODE,
                      float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(MODES[wanted.mode]))
        elif wanted.armed is True and not armed:
            self._ask(f"armed:{True}", "arm", mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        if (mode == wanted.mode and (wanted.armed is None or wanted.armed == armed)):
            self._set_fault(None)

    def _ask(self, key: str, what: str, command: int, *params: float) -> None:
        now = time.monotonic()
        if self._settled.get(key, 0.0) > now or self._blocked.get(key, 0.0) > now:
            return
        group = key.split(":")[0]
        for other in [k for k in self._settled if k.startswith(group) and k != key]:
            del self._settled[other]  # asking for something else: the old answer no longer holds
        try:
            result = self.link.command(command, *params, timeout_s=self.ack_timeout_s)
        except CommandTimeout as exc:
            self._blocked[key] = time.monotonic() + self.retry_s
            self._set_fault(f"autopilot: {exc}")
            return
        if result.accepted:
            self._settled[key] = time.monotonic() + self.settle_s
            self._event(f"autopilot accepted {what}")
            return
        self._blocked[key] = time.monotonic() + self.retry_s
        self._stop.wait(0.1)  # a STATUSTEXT may follow its COMMAND_ACK
        reasons = self.reasons(now - self.reasons_s)
        if what == "arm":
            why = "; ".join(reasons) or "no reason given"
            self._set_fault(f"waiting for the autopilot to arm: {why} ({result.result_name})")
        else:
            extra = f" ({'; '.join(reasons)})" if reasons else ""
            self._set_fault(f"autopilot refused {what}: {result.result_name}{extra}")

    def reasons(self, since_mono_s: float) -> list[str]:
        """The autopilot's arming and warning lines since then, newest last, each once."""
        out: list[str] = []
        for t in self.link.status_texts(since_mono_s):
            text = t.text.strip()
            if (text.startswith(("PreArm", "Arm")) or t.severity <= MAV_SEVERITY_WARNING) \
                    and text not in out:
                out.append(text)
        return out[-3:]

    def _set_fault(self, text: str | None) -> None:
        with self._lock:
            old, self._fault = self._fault, text
        if text != old and text is not None:
            log.warning("%s", text)
            self._event(text)

    def _event(self, text: str) -> None:
        self.events.append((time.monotonic(), text))
        del self.events[:-50]
