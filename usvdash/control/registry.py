"""Controller registry: name -> PluginSpec (module, class, one-line description), imported lazily."""

from __future__ import annotations

import importlib
from typing import Any

from usvdash.config import ThrusterSettings, VehicleSettings
from usvdash.control.base import Controller
from usvdash.errors import UnknownNameError
from usvdash.registry import PluginSpec

CONTROLLERS: dict[str, PluginSpec] = {
    "pid": PluginSpec(
        "usvdash.control.pid", "PidController",
        "PID heading (gyro derivative, filtered, anti-windup) + PI surge with drag feed-forward",
    ),
    "smc": PluginSpec(
        "usvdash.control.smc", "SmcController",
        "sliding mode heading and surge with a boundary layer (sat) against chattering",
    ),
    "lqr": PluginSpec(
        "usvdash.control.lqr", "LqrController",
        "LQR on the error state with integral action, Bryson weights, Riccati gains",
    ),
}


def available_controllers() -> dict[str, str]:
    """``{name: one-line description}`` of every registered controller."""
    return {name: spec.description for name, spec in CONTROLLERS.items()}


def controller_class(name: str) -> type:
    """The controller class behind ``name`` (imports its module)."""
    if name not in CONTROLLERS:
        raise UnknownNameError("controller", name, CONTROLLERS)
    spec = CONTROLLERS[name]
    return getattr(importlib.import_module(spec.module), spec.factory)


def make_controller(
    name: str,
    *,
    vehicle: VehicleSettings | None = None,
    thrusters: ThrusterSettings | None = None,
    **gains: Any,
) -> Controller:
    """A fresh controller, in reset state.

    Args:
        name: one of ``available_controllers()``; else UnknownNameError listing them.
        vehicle: the plant the model-based laws use (default: the reference catamaran).
        thrusters: per-side limits, for anti-windup (default: -25..50 N).
        **gains: overrides of the controller's gains dataclass; an unknown name raises
            ConfigError listing the valid gains.

    Returns:
        An object with ``reset()``, ``step(state, setpoint, dt_s) -> Wrench``, ``fault`` and
        ``bumpless(state, setpoint, wrench)`` (preload for a runtime switch).
    """
    cls = controller_class(name)
    return cls(vehicle=vehicle, thrusters=thrusters, **gains)
