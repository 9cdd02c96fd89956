"""The actuator plug point: a two-method protocol and a name -> factory table.

Families are imported only when made (``make_actuator``), so listing them never imports
python-can or a simulator.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from usvdash.registry import PluginSpec, Registry
from usvdash.types import Thrust


@runtime_checkable
class Actuator(Protocol):
    """Where gated thrust goes. ``stop()`` must be safe at any time, from any state, repeatedly."""

    def send(self, thrust: Thrust) -> None: ...

    def stop(self) -> None: ...


@runtime_checkable
class FollowsSupervisor(Protocol):
    """An actuator with its own modes (an autopilot): told each period what the supervisor decided.

    The control loop calls ``follow_supervisor(gate_mode)`` after every gate decision and shows
    ``fault`` (a refused mode change, say) on the page.
    """

    def follow_supervisor(self, gate_mode: str) -> None: ...

    @property
    def fault(self) -> str | None: ...


ACTUATORS: Registry[Actuator] = Registry("actuator")
"""Each family's constructor keywords are its parameters (``control.actuator_params``)."""
ACTUATORS.register("sim", PluginSpec(
    "usvdash.control.actuators.sim", "SimActuator", "the embedded simulator's thrusters",
    injected=("world",),
))
ACTUATORS.register("can", PluginSpec(
    "usvdash.control.actuators.can", "VescCanActuator",
    "two VESC motor controllers on a CAN bus (python-can), current control",
    needs=("can",),
))
ACTUATORS.register("mavlink", PluginSpec(
    "usvdash.control.actuators.mavlink", "MavlinkActuator",
    "an ArduPilot skid-steer boat over MAVLink: guided velocity targets or RC overrides",
    needs=("pymavlink",), injected=("vehicle",),
))


def actuator_names() -> list[str]:
    """The registered actuator names, sorted."""
    return sorted(ACTUATORS.names())


def make_actuator(name: str, **params: Any) -> Actuator:
    """Create the actuator registered as ``name`` with its keyword parameters.

    Args:
        name: one of ``actuator_names()`` ("sim", "can", "mavlink").
        **params: the family's constructor arguments (e.g. ``world=`` for "sim";
            ``channel=``, ``interface=``, ``left_id=`` ... for "can").

    Raises:
        UnknownNameError: ``name`` is not registered (the message lists the choices).
        ConfigError: a parameter is unknown or invalid (``world`` is the loop's to pass).
    """
    return ACTUATORS.make(name, **params)
