"""Heading/surge controllers (pid, smc, lqr), their registry and the thrust mixer.

The supervisor (lease, arming, teleop, e-stop, the gate) and actuators live in ``usvdash.control.supervisor`` and
``usvdash.control.actuators``.
"""

from usvdash.control.base import Controller
from usvdash.control.mixer import Mixer, MixResult
from usvdash.control.registry import available_controllers, make_controller

__all__ = ["Controller", "Mixer", "MixResult", "available_controllers", "make_controller"]
