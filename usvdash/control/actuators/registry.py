"""The actuator plug point: a two-method protocol and a name -> factory table.

Families are imported only when made (``make_actuator``), so listing them never imports
python-can or a simulator.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from usvdash.registry import PluginSpec, build
from usvdash.types import Thrust


@runtime_checkable
class Actuator(Protocol):
    """Where gated thrust goes. ``stop()`` must be safe at any time, from any state, repeatedly."""

    def send(self, thrust: Thrust) -> None: ...

    def stop(self) -> None: ...


ACTUATORS: dict[str, PluginSpec] = {
    "sim": PluginSpec(
        "usvdash.control.actuators.sim", "SimActuator", "the embedded simulator's thrusters"
    ),
    "can": PluginSpec(
        "usvdash.control.actuators.can",
        "VescCanActuator",
        "two VESC motor controllers on a CAN bus (python-can), current control",
    ),
    "mavlink": PluginSpec(
        "usvdash.control.actuators.mavlink",
        "MavlinkActuator",
        "an ArduPilot skid-steer boat via RC overrides over MAVLink (needs pymavlink)",
    ),
}


def actuator_names() -> list[str]:
    return sorted(ACTUATORS)


def make_actuator(name: str, **params: Any) -> Actuator:
    """Create the actuator registered as ``name`` with its keyword parameters.

    Args:
        name: one of ``actuator_names()`` ("sim", "can", "mavlink").
        **params: the family's constructor arguments (e.g. ``world=`` for "sim";
            ``channel=``, ``interface=``, ``left_id=`` ... for "can").

    Raises:
        UnknownNameError: ``name`` is not registered (the message lists the choices).
        ConfigError: a parameter is unknown or invalid.
    """
    return build("actuator", name, ACTUATORS, params)
