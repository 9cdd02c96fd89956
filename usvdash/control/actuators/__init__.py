"""Actuators: where the safety gate's thrust goes (simulator thrusters, VESCs on CAN)."""

from usvdash.control.actuators.registry import Actuator, actuator_names, make_actuator

__all__ = ["Actuator", "actuator_names", "make_actuator"]
