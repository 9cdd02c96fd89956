"""One control period: setpoint -> controller -> mixer -> supervisor gate -> actuator.

The same object runs behind ``usvdash serve`` (a thread on the wall clock) and ``usvdash trial``
(stepped on the simulator's clock), so a trial measures what the boat does. Nothing here can stop
the period from ending with a command sent: a controller fault gives no autonomous thrust, an
actuator that raises is stopped and reported, and each fault clears when its cause clears.

A controller switch (from the API's thread) is queued and applied at the start of the next
period; the new controller starts from reset and, when the boat is under way, is preloaded so its
first output matches the last wrench (bumpless transfer). Only the newest request is kept, and
none is lost between two periods.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

from usvdash.control.actuators.registry import Actuator, FollowsSupervisor
from usvdash.control.base import Controller
from usvdash.control.mixer import Mixer
from usvdash.control.supervisor import GateDecision, Supervisor, TrackingHealth
from usvdash.errors import ThrustWithheld
from usvdash.types import NavState, Setpoint, Thrust, Wrench

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ControlOutput:
    """What one period decided: the thrust sent and why."""

    thrust: Thrust
    wrench: Wrench | None
    """The controller's output before mixing (None: the controller did not run)."""
    decision: GateDecision
    saturated: bool
    faults: tuple[str, ...]


class ControlLoop:
    """Controller, mixer, supervisor and actuator for one boat.

    Args:
        make_controller: builds a controller by registry name (the settings' gains applied).
        controller: the name of the first controller.
        mixer: per-side limits shared by autonomy and teleop.
        supervisor: the gate and everything it remembers (lease, arming, teleop, e-stop).
        actuator: where the gated thrust goes.
    """

    def __init__(
        self,
        make_controller: Callable[[str], Controller],
        controller: str,
        mixer: Mixer,
        supervisor: Supervisor,
        actuator: Actuator,
    ) -> None:
        self._make = make_controller
        self._name, self._controller = controller, make_controller(controller)
        self.mixer = mixer
        self.supervisor = supervisor
        self.actuator = actuator
        self._switch_lock = threading.Lock()
        self._pending: tuple[str, Controller] | None = None
        self._send_lock = threading.Lock()  # an e-stop cannot slip between the gate and the send
        self._wrench = Wrench(0.0, 0.0)
        self._faults: dict[str, str] = {}
        self.last = Thrust.zero()

    @property
    def controller_name(self) -> str:
        with self._switch_lock:
            return self._pending[0] if self._pending else self._name

    def switch_controller(self, name: str) -> None:
        """Use ``name`` from the next period on; raises (in the caller) like the registry."""
        controller = self._make(name)
        with self._switch_lock:
            self._pending = (name, controller)

    def step(
        self, nav: NavState | None, setpoint: Setpoint | None, health: TrackingHealth, dt_s: float
    ) -> ControlOutput:
        """One period: decide and send. Never raises."""
        wrench: Wrench | None = None
        auto: Thrust | None = None
        saturated = False
        try:
            wrench, auto, saturated = self._autonomy(nav, setpoint, dt_s)
        except Exception as exc:  # a broken law must not stop the period
            log.exception("controller step failed")
            self._faults["controller"] = f"controller {self._name}: {exc}"
        with self._send_lock:
            decision = self.supervisor.step(auto, health, self.mixer, nav)
            self._send(decision.thrust)
            self._follow(decision.mode)
        return ControlOutput(self.last, wrench, decision, saturated, self.faults)

    def estop(self, client_id: str | None) -> None:
        """Latch the e-stop and stop the thrusters now, not at the next period."""
        with self._send_lock:
            self.supervisor.estop(client_id)
            self._stop_actuator()
            self._follow("estop")

    @property
    def faults(self) -> tuple[str, ...]:
        return tuple(self._faults.values())

    # ------------------------------------------------------------------ internals
    def _autonomy(
        self, nav: NavState | None, setpoint: Setpoint | None, dt_s: float
    ) -> tuple[Wrench | None, Thrust | None, bool]:
        with self._switch_lock:
            pending, self._pending = self._pending, None
        under_way = nav is not None and setpoint is not None
        if pending is not None:
            name, controller = pending
            controller.reset()
            if under_way:
                assert nav is not None and setpoint is not None
                controller.bumpless(nav.vehicle_state(), setpoint, self._wrench)
            self._name, self._controller = name, controller
        if nav is None or not nav.healthy:
            why = "no navigation yet" if nav is None else (nav.fault or "non-finite navigation")
            self._faults["navigation"] = f"navigation: {why}"
            self._controller.reset()
            return None, None, False
        self._faults.pop("navigation", None)
        if setpoint is None:
            self._controller.reset()  # nothing to integrate towards
            self._faults.pop("controller", None)
            return None, None, False
        wrench = self._controller.step(nav.vehicle_state(), setpoint, dt_s)
        if self._controller.fault:
            self._faults["controller"] = f"controller {self._name}: {self._controller.fault}"
            return wrench, None, False
        self._faults.pop("controller", None)
        self._wrench = wrench
        mixed = self.mixer.mix_info(wrench)
        return wrench, mixed.thrust, mixed.saturated

    def _send(self, thrust: Thrust) -> None:
        try:
            self.actuator.send(thrust)
            self.last = thrust
            self._faults.pop("actuator", None)
        except ThrustWithheld as exc:  # the actuator sent zero itself and says why: not a crash
            self.last = Thrust.zero()
            self._faults["actuator"] = str(exc)
        except Exception as exc:  # keep the loop alive; stop what can be stopped
            log.exception("actuator send failed")
            self._faults["actuator"] = f"actuator: {exc}"
            self._stop_actuator()

    def _follow(self, gate_mode: str) -> None:
        """An autopilot follows the supervisor's mode (HOLD, disarm on e-stop); its fault is shown."""
        if not isinstance(self.actuator, FollowsSupervisor):
            return
        try:
            self.actuator.follow_supervisor(gate_mode)
            fault = self.actuator.fault
        except Exception as exc:
            log.exception("actuator mode follow failed")
            fault = f"{exc}"
        if fault:
            self._faults["autopilot"] = fault
        else:
            self._faults.pop("autopilot", None)

    def _stop_actuator(self) -> None:
        self.last = Thrust.zero()
        try:
            self.actuator.stop()
        except Exception as exc:
            log.exception("actuator stop failed")
            self._faults["actuator"] = f"actuator: {exc}"
