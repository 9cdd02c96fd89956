"""Controller registry: name -> PluginSpec (module, class, gains dataclass), imported lazily.

The gains dataclass is the parameter list (``control.gains.<name>`` in the settings); the plant
(``vehicle``) and the thruster limits (``thrusters``) are injected by whoever builds the loop.
Importing this module loads neither the settings nor a law, so the CLI checks a name cheaply.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from usvdash.registry import PluginSpec, Registry

if TYPE_CHECKING:  # the settings (pydantic) and the laws load on use: a name check stays light
    from usvdash.config import ThrusterSettings, VehicleSettings
    from usvdash.control.base import Controller


def _check_gains(name: str, cls: type, gains: dict[str, Any]) -> Any:
    from usvdash.control.base import check_gains

    return check_gains(name, cls, gains)


CONTROLLERS: Registry[Controller] = Registry("controller", check_params=_check_gains)
"""The gains' value rules (finite, > 0, ...) are ``check_gains``'s, at load as at build."""
for _name, _spec in {
    "pid": PluginSpec(
        "usvdash.control.pid", "PidController",
        "PID heading (gyro derivative, filtered, anti-windup) + PI surge with drag feed-forward",
        params="usvdash.control.pid:PidGains", injected=("vehicle", "thrusters"),
    ),
    "smc": PluginSpec(
        "usvdash.control.smc", "SmcController",
        "sliding mode heading and surge with a boundary layer (sat) against chattering",
        params="usvdash.control.smc:SmcGains", injected=("vehicle", "thrusters"),
    ),
    "lqr": PluginSpec(
        "usvdash.control.lqr", "LqrController",
        "LQR on the error state with integral action, Bryson weights, Riccati gains",
        params="usvdash.control.lqr:LqrGains", injected=("vehicle", "thrusters"),
    ),
}.items():
    CONTROLLERS.register(_name, _spec)


def available_controllers() -> dict[str, str]:
    """``{name: one-line description}`` of every registered controller."""
    return {name: spec.description for name, spec in CONTROLLERS.specs().items()}


def controller_class(name: str) -> type:
    """The controller class behind ``name`` (imports its module)."""
    return CONTROLLERS.factory(name)  # type: ignore[return-value]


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
    return CONTROLLERS.make(name, vehicle=vehicle, thrusters=thrusters, **gains)
