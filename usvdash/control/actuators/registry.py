"""The actuator plug point: a two-method protocol and a name -> factory table.

Families are imported only when made (``make_actuator``), so listing them never imports
python-can or a simulator.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from usvdash.errors import ConfigError, UnknownNameError
from usvdash.types import Thrust


@runtime_checkable
class Actuator(Protocol):
    """Where gated thrust goes. ``stop()`` must be safe at any time, from any state, repeatedly."""

    def send(self, thrust: Thrust) -> None: ...

    def stop(self) -> None: ...


@dataclass(frozen=True)
class ActuatorSpec:
    """Where a family lives: ``module:factory`` and a one-line description for the UI."""

    module: str
    factory: str
    description: str


ACTUATORS: dict[str, ActuatorSpec] = {
    "sim": ActuatorSpec(
        "usvdash.control.actuators.sim", "SimActuator", "the embedded simulator's thrusters"
    ),
    "can": ActuatorSpec(
        "usvdash.control.actuators.can",
        "VescCanActuator",
        "two VESC motor controllers on a CAN bus (python-can), current control",
    ),
    "mavlink": ActuatorSpec(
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
    spec = ACTUATORS.get(name)
    if spec is None:
        raise UnknownNameError("actuator", name, ACTUATORS)
    factory = getattr(importlib.import_module(spec.module), spec.factory)
    signature = inspect.signature(factory)
    accepted = [p.name for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise ConfigError(
            f"actuator '{name}' has no parameter {', '.join(map(repr, unknown))};"
            f" choose from: {', '.join(accepted)}"
        )
    try:
        signature.bind(**params)
    except TypeError as exc:  # a missing required keyword
        raise ConfigError(f"actuator '{name}': {exc}") from exc
    return factory(**params)
