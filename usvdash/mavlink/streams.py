"""Telemetry streams at the rates an ArduPilot autopilot really grants, asked again when lost.

``MAV_CMD_SET_MESSAGE_INTERVAL`` is a request, not a setting that sticks (seen on Rover SITL):

- a rate faster than the main loop allows (``SCHED_LOOP_RATE``, 50 Hz by default, takes 40 Hz at
  most) is DENIED with a STATUSTEXT, and the stream stays at its ``SRn_*`` default (~1 Hz);
- a message the autopilot cannot send (``OBSTACLE_DISTANCE`` with no proximity sensor) is
  DENIED; one it accepts may still never come (``DISTANCE_SENSOR`` with no rangefinder);
- intervals asked while it boots are reset from ``SRn_*`` on its first send cycle, and a reboot
  or a new connection forgets them all.

So ``StreamRates.tick()`` (called every ``check_s`` from the navigation source's thread): asks
for each stream; on DENIED or FAILED asks again at ``step_down`` times the rate, down to
``min_hz``, then gives up until the next connection; once ACCEPTED, checks the rate that
actually arrives and asks again when it is under half of what was granted (at most every
``settle_s``); forgets every answer on a new connection (``MavlinkLink.generation``) or a reboot
(``time_boot_ms`` going back). ``state(name)`` says what was asked, granted and received.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

from usvdash.mavlink.link import CommandTimeout, MavlinkLink, Message

log = logging.getLogger(__name__)

NEVER_SENT_ASKS = 3
"""A stream accepted this many times that never arrived is one the autopilot has no sensor for."""


@dataclass
class StreamState:
    """One stream: what we want, what we ask, the autopilot's answer and what arrives."""

    wanted_hz: float
    asked_hz: float
    granted_hz: float | None = None
    result: str = "not asked yet"
    given_up: bool = False
    asked_at_s: float = -1e9
    accepted_asks: int = 0
    asks: int = 0


class StreamRates:
    """Keeps the autopilot's telemetry streams at the best rates it grants.

    Args:
        link: the autopilot's link.
        wanted_hz: message name -> rate to ask (Hz; 0 stops the stream).
        step_down: after a refusal, ask this fraction of the refused rate.
        min_hz: below this, give up on the stream (until a new connection or reboot).
        settle_s: a granted stream must arrive at half its rate within this long, or is asked again.
        ack_timeout_s: how long to wait for each ``COMMAND_ACK``.
    """

    def __init__(self, link: MavlinkLink, wanted_hz: dict[str, float], *, step_down: float = 0.8,
                 min_hz: float = 1.0, settle_s: float = 2.0, ack_timeout_s: float = 0.8) -> None:
        self.link = link
        self.step_down, self.min_hz = step_down, min_hz
        self.settle_s, self.ack_timeout_s = settle_s, ack_timeout_s
        self._ids = {name: int(getattr(link.mavlink, f"MAVLINK_MSG_ID_{name}")) for name in wanted_hz}
        self._states = {name: StreamState(hz, hz) for name, hz in wanted_hz.items()}
        self._generation = link.generation
        self._boot_ms: int | None = None
        self._rebooted = False
        self.resets = 0
        link.add_listener(self._on_message)

    # ------------------------------------------------------------------ what it reports
    def state(self, name: str) -> StreamState:
        return self._states[name]

    @property
    def acknowledged(self) -> set[str]:
        """Streams with a final answer: granted, or given up on."""
        return {n for n, s in self._states.items() if s.granted_hz is not None or s.given_up}

    @property
    def refused(self) -> set[str]:
        """Streams given up on (refused at every rate down to ``min_hz``, or never sent)."""
        return {n for n, s in self._states.items() if s.given_up}

    def want(self, name: str, rate_hz: float) -> None:
        """Ask for ``name`` at ``rate_hz`` from now on (0 stops it)."""
        s = self._states[name]
        s.wanted_hz = s.asked_hz = float(rate_hz)
        s.granted_hz, s.given_up, s.accepted_asks, s.result = None, False, 0, "not asked yet"

    # ------------------------------------------------------------------ the work
    def tick(self, now_mono_s: float | None = None) -> None:
        """One round: forget answers after a reconnect or reboot, ask what needs asking."""
        if self.link.generation != self._generation or self._rebooted:
            why = "a new connection" if self.link.generation != self._generation else "a reboot"
            log.info("mavlink: asking for every stream again after %s", why)
            self._generation, self._rebooted = self.link.generation, False
            self.resets += 1
            for name, s in self._states.items():
                self._states[name] = StreamState(s.wanted_hz, s.wanted_hz)
        for name, s in self._states.items():
            now = time.monotonic() if now_mono_s is None else now_mono_s
            if s.given_up or not self._needs_asking(name, s, now):
                continue
            if not self._ask(name, s):
                return  # no answer: the autopilot is not there; try again next round

    def _needs_asking(self, name: str, s: StreamState, now: float) -> bool:
        if s.granted_hz is None:
            return True
        if s.granted_hz <= 0 or now - s.asked_at_s < self.settle_s:
            return False
        got_hz = self.link.received_hz(name, window_s=self.settle_s, now_mono_s=now)
        if got_hz >= 0.5 * s.granted_hz:
            return False
        if self.link.count(name) == 0 and s.accepted_asks >= NEVER_SENT_ASKS:
            s.given_up, s.result = True, "accepted but never sent (no such sensor?)"
            log.info("mavlink: %s accepted %d times but never sent; not asking again", name,
                     s.accepted_asks)
            return False
        log.info("mavlink: %s arrives at %.1f Hz, %.1f Hz granted; asking again", name, got_hz,
                 s.granted_hz)
        return True

    def _ask(self, name: str, s: StreamState) -> bool:
        """One request; False when it went unanswered."""
        s.asks += 1
        try:
            result = self.link.request_interval(self._ids[name], s.asked_hz if s.asked_hz > 0 else -1,
                                                timeout_s=self.ack_timeout_s)
        except CommandTimeout:
            s.result = "no COMMAND_ACK"
            return False
        s.asked_at_s = time.monotonic()
        s.result = result.result_name
        if result.accepted:
            s.granted_hz = s.asked_hz
            s.accepted_asks += 1
            return True
        if result.result == self.link.mavlink.MAV_RESULT_UNSUPPORTED:
            s.given_up = True
            return True
        lower = s.asked_hz * self.step_down
        if lower < self.min_hz:
            s.given_up = True
            log.info("mavlink: %s refused down to %.1f Hz (%s); not asking again", name,
                     s.asked_hz, result.result_name)
        else:
            log.info("mavlink: %s at %.1f Hz %s; asking %.1f Hz", name, s.asked_hz,
                     result.result_name, lower)
            s.asked_hz = lower
        return True

    def _on_message(self, msg: Message) -> None:
        """A ``time_boot_ms`` that goes back by more than a second: the autopilot rebooted."""
        if msg.get_type() != "ATTITUDE":
            return
        boot_ms = int(msg.time_boot_ms)
        if self._boot_ms is not None and boot_ms < self._boot_ms - 1000:
            self._rebooted = True
        self._boot_ms = boot_ms

    def close(self) -> None:
        self.link.remove_listener(self._on_message)
