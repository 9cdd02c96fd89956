"""What every heading/surge controller shares: the plant model, gain checking, fault handling.

A controller turns ``(state, setpoint, dt_s)`` into a ``Wrench(t1_n, t2_n)``: ``t1_n`` the total
(surge) thrust and ``t2_n`` the differential thrust, ``T_L = T1/2 - T2/2``, ``T_R = T1/2 + T2/2``.
The plant all three laws use (docs/control.md, REFERENCE.md 3):

    (m + m11) u' = -d_u1 u - d_u2 |u| u + T1
    psi'         = r
    (Izz + m66) r' = -d_r1 r - d_r2 |r| r + l T2

The base class checks inputs once, so a NaN or infinite state, setpoint or ``dt_s`` never reaches a
law: the step returns ``Wrench(0, 0)`` and sets ``fault`` (cleared by the next good step).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

from usvdash.config import ThrusterSettings, VehicleSettings
from usvdash.control.mixer import Mixer
from usvdash.errors import ConfigError
from usvdash.types import Setpoint, VehicleState, Wrench

ZERO_WRENCH = Wrench(0.0, 0.0)


@runtime_checkable
class Controller(Protocol):
    """The interface the live loop and the trials code against."""

    fault: str | None

    def reset(self) -> None: ...

    def step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench: ...

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """Preload internal state so the first step gives about ``wrench`` (controller switch)."""
        ...


@dataclass(frozen=True)
class Plant:
    """Rigid-body + added-mass inertias and drag coefficients of the reference catamaran."""

    m_kg: float
    i_kg_m2: float
    arm_m: float
    d_u1: float
    d_u2: float
    d_r1: float
    d_r2: float

    @classmethod
    def from_settings(cls, v: VehicleSettings) -> Plant:
        return cls(
            m_kg=v.mass_kg + v.added_mass_surge_kg,
            i_kg_m2=v.izz_kg_m2 + v.added_mass_yaw_kg_m2,
            arm_m=v.thruster_arm_m,
            d_u1=v.surge_drag_lin_n_s_m,
            d_u2=v.surge_drag_quad_n_s2_m2,
            d_r1=v.yaw_drag_lin_n_m_s,
            d_r2=v.yaw_drag_quad_n_m_s2,
        )

    def surge_drag_n(self, u_m_s: float) -> float:
        """``d_u1 u + d_u2 |u| u``: the thrust that holds surge speed ``u`` in still water."""
        return self.d_u1 * u_m_s + self.d_u2 * abs(u_m_s) * u_m_s

    def yaw_drag_n_m(self, r_rad_s: float) -> float:
        return self.d_r1 * r_rad_s + self.d_r2 * abs(r_rad_s) * r_rad_s


def check_gains(controller: str, gains_cls: type, overrides: dict[str, Any]) -> Any:
    """Build the frozen gains dataclass; unknown names or non-finite values raise ConfigError."""
    valid = [f.name for f in dataclasses.fields(gains_cls)]
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        raise ConfigError(
            f"{controller} gain '{unknown[0]}' unknown; valid gains: {', '.join(valid)}"
        )
    clean: dict[str, float] = {}
    for name, value in overrides.items():
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ConfigError(
                f"{controller} gain '{name}' must be a number, got {value!r}"
            ) from None
        if not math.isfinite(number):
            raise ConfigError(f"{controller} gain '{name}' must be finite, got {value!r}")
        clean[name] = number
    gains = gains_cls(**clean)
    for name in getattr(gains_cls, "POSITIVE", ()):
        if getattr(gains, name) <= 0:
            raise ConfigError(f"{controller} gain '{name}' must be > 0, got {getattr(gains, name)}")
    for name in getattr(gains_cls, "NON_NEGATIVE", ()):
        if getattr(gains, name) < 0:
            raise ConfigError(f"{controller} gain '{name}' must be >= 0, got {getattr(gains, name)}")
    return gains


class BaseController:
    """Input checks, fault flag and the plant/mixer every law needs; subclasses write ``_step``."""

    name: ClassVar[str] = "base"
    gains_cls: ClassVar[type]

    def __init__(
        self,
        *,
        vehicle: VehicleSettings | None = None,
        thrusters: ThrusterSettings | None = None,
        **gains: Any,
    ) -> None:
        self.gains = check_gains(self.name, self.gains_cls, gains)
        self.plant = Plant.from_settings(vehicle or VehicleSettings())
        self.mixer = Mixer.from_settings(thrusters or ThrusterSettings())
        self.fault: str | None = None
        self.reset()

    def reset(self) -> None:
        """Forget all internal state (integrators, filters)."""
        self.fault = None

    def bumpless(self, state: VehicleState, setpoint: Setpoint, wrench: Wrench) -> None:
        """Preload internal state so the first step gives about ``wrench`` (controller switch).

        The default does nothing: a memoryless law has no state to preload.
        """

    def step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench:
        """One control step.

        Args:
            state: heading ``psi_rad`` (CCW from east), surge ``u_m_s``, yaw rate ``r_rad_s``.
            setpoint: desired heading ``psi_rad`` and surge ``u_m_s``.
            dt_s: time since the previous step, > 0.

        Returns:
            ``Wrench(t1_n, t2_n)``; ``Wrench(0, 0)`` with ``fault`` set when an input is not finite.
        """
        bad = _first_bad(state, setpoint, dt_s)
        if bad is not None:
            self.fault = bad
            return ZERO_WRENCH
        wrench = self._step(state, setpoint, dt_s)
        if not (math.isfinite(wrench.t1_n) and math.isfinite(wrench.t2_n)):
            self.reset()
            self.fault = f"{self.name} produced a non-finite wrench; state reset"
            return ZERO_WRENCH
        self.fault = None
        return wrench

    def _step(self, state: VehicleState, setpoint: Setpoint, dt_s: float) -> Wrench:
        raise NotImplementedError


def _first_bad(state: VehicleState, setpoint: Setpoint, dt_s: float) -> str | None:
    for label, value in (
        ("state.psi_rad", state.psi_rad),
        ("state.u_m_s", state.u_m_s),
        ("state.r_rad_s", state.r_rad_s),
        ("setpoint.psi_rad", setpoint.psi_rad),
        ("setpoint.u_m_s", setpoint.u_m_s),
    ):
        if not math.isfinite(value):
            return f"{label} is {value}; zero thrust"
    if not (math.isfinite(dt_s) and dt_s > 0):
        return f"dt_s must be finite and > 0, got {dt_s}; zero thrust"
    return None


def sat(x: float) -> float:
    """Saturation ``sat(x) = clip(x, -1, 1)`` (the boundary layer of the sliding mode law)."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
