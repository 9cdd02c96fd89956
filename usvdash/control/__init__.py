"""Heading/surge controllers (pid, smc, lqr), their registry and the thrust mixer.

The supervisor (lease, arming, teleop, e-stop, the gate) and actuators live in ``usvdash.control.supervisor`` and
``usvdash.control.actuators``. Names are imported lazily (PEP 562), so the registry's names are
readable without the settings or a control law.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from usvdash.control.base import Controller
    from usvdash.control.mixer import Mixer, MixResult
    from usvdash.control.registry import available_controllers, make_controller

_EXPORTS = {
    "Controller": "usvdash.control.base",
    "Mixer": "usvdash.control.mixer",
    "MixResult": "usvdash.control.mixer",
    "available_controllers": "usvdash.control.registry",
    "make_controller": "usvdash.control.registry",
}
__all__ = ["Controller", "MixResult", "Mixer", "available_controllers", "make_controller"]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'usvdash.control' has no attribute '{name}'")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
