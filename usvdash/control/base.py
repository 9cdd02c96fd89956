"""What every heading/surge controller shares: the plant model, gain checking, fault handling.

A controller turns ``(state, setpoint, dt_s)`` into a ``Wrench(t1_n, t2_n)``: ``t1_n`` the total
(surge) thrust and ``t2_n`` the differential thrust, ``T_L = T1/2 - T2/2``, ``T_R = T1/2 + T2/2``.
The plant all three laws use (docs/control.md, REFERENCE.md 3):

    (m + m11) u' = -d_u1 u - d_u2 |u| u + T1
    psi'         = r
    (Izz + m66) r' = -d_r1 r - d_r2 |r| r + l T2

The base class checks inputs once, so a NaN or infinite state, setpoint or ``dt_s`` never reaches a
law: the step returns ``Wrench(0, 0)`` and sets ``fault`` (cleared by the next good step). It then
passes the heading and the yaw rate through ``HeadingFilter`` (gain ``psi_filter_rad_s``, every
law's gains; 0 turns it off), so the laws see the compass averaged over the gyro, not its noise.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

from usvdash.config import ThrusterSettings, VehicleSettings
from usvdash.control.design import nomoto
from usvdash.control.heading_filter import HeadingFilter
from usvdash.control.mixer import Mixer
from usvdash.errors import ConfigError
from usvdash.types import Setpoint, VehicleState, Wrench, wrap_angle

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
    d_r1_eff: float = math.nan
    """Linear yaw damping at cruise with the sway-yaw coupling (``l / K`` of the Nomoto model)."""
    i_eff_kg_m2: float = math.nan
    """Yaw inertia of the Nomoto model (``l T / K``); ``i_kg_m2`` without coupling."""
    cruise_m_s: float = 1.5

    def __post_init__(self) -> None:
        if math.isnan(self.d_r1_eff):
            object.__setattr__(self, "d_r1_eff", self.d_r1)
        if math.isnan(self.i_eff_kg_m2):
            object.__setattr__(self, "i_eff_kg_m2", self.i_kg_m2)

    @classmethod
    def from_settings(cls, v: VehicleSettings) -> Plant:
        nm = nomoto(v, v.cruise_speed_m_s)
        return cls(
            m_kg=v.mass_kg + v.added_mass_surge_kg,
            i_kg_m2=v.izz_kg_m2 + v.added_mass_yaw_kg_m2,
            arm_m=v.thruster_arm_m,
            d_u1=v.surge_drag_lin_n_s_m,
            d_u2=v.surge_drag_quad_n_s2_m2,
            d_r1=v.yaw_drag_lin_n_m_s,
            d_r2=v.yaw_drag_quad_n_m_s2,
            d_r1_eff=nm.damping_n_s_rad * v.thruster_arm_m,
            i_eff_kg_m2=nm.inertia_n_s2_rad * v.thruster_arm_m,
            cruise_m_s=v.cruise_speed_m_s,
        )

    def surge_drag_n(self, u_m_s: float) -> float:
        """``d_u1 u + d_u2 |u| u``: the thrust that holds surge speed ``u`` in still water."""
        return self.d_u1 * u_m_s + self.d_u2 * abs(u_m_s) * u_m_s

    def yaw_drag_n_m(self, r_rad_s: float) -> float:
        """``d_r1_eff r + d_r2 |r| r``: the yaw moment that holds rate ``r`` at cruise."""
        return self.d_r1_eff * r_rad_s + self.d_r2 * abs(r_rad_s) * r_rad_s

    def feedforward_speed_m_s(self, state: VehicleState, u_d_m_s: float) -> float:
        """The speed through the water the drag feed-forward is taken at, for a set ``u_d``.

        ``u_m_s`` (the navigation's surge) may be over ground; when the navigation also gives
        the surge through the water ``u_w``, the along-bow current ``u - u_w`` is taken off:
        ``u_d - (u - u_w)``. Without it, ``u_d``.
        """
        u_w = state.u_water_m_s
        if u_w is None or not math.isfinite(u_w):
            return u_d_m_s
        return u_d_m_s - (state.u_m_s - u_w)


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

    @staticmethod
    def derive(vehicle: VehicleSettings, thrusters: ThrusterSettings) -> dict[str, float]:
        """Default gains derived from the vehicle (``usvdash.control.design``); none here."""
        return {}

    def __init__(
        self,
        *,
        vehicle: VehicleSettings | None = None,
        thrusters: ThrusterSettings | None = None,
        **gains: Any,
    ) -> None:
        vehicle = vehicle or VehicleSettings()
        thrusters = thrusters or vehicle.thrusters
        derived = self.derive(vehicle, thrusters)
        self.derived_gains = derived
        """The gains the design rules gave for this vehicle (user gains override them)."""
        self.gains = check_gains(self.name, self.gains_cls, {**derived, **gains})
        self.plant = Plant.from_settings(vehicle)
        self.mixer = Mixer.from_settings(thrusters)
        self.fault: str | None = None
        self.reset()

    def reset(self) -> None:
        """Forget all internal state (integrators, filters)."""
        self.fault = None
        self._heading = HeadingFilter(getattr(self.gains, "psi_filter_rad_s", 0.0))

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
        if self._heading.w_rad_s > 0.0:
            psi, r = self._heading.update(state.psi_rad, state.r_rad_s, dt_s)
            state = VehicleState(  # not dataclasses.replace(): that is several times slower
                x_m=state.x_m, y_m=state.y_m, psi_rad=psi, u_m_s=state.u_m_s, v_m_s=state.v_m_s,
                r_rad_s=r, roll_rad=state.roll_rad, pitch_rad=state.pitch_rad, t_s=state.t_s,
                u_water_m_s=state.u_water_m_s)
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


class SetpointRate:
    """The setpoint heading's rate, ``r_d += dt / (tau + dt) (wrap(psi_d[k] - psi_d[k-1]) / dt - r_d)``.

    ``|r_d| <= limit``. An increment larger than ``jump_rad`` in one step is a new setpoint (an
    operator's step, a new target), not a rate: it counts as zero, so a step gives no kick.
    """

    def __init__(self, tau_s: float, limit_rad_s: float = 0.5, jump_rad: float = 0.1) -> None:
        self.tau_s, self.limit_rad_s, self.jump_rad = tau_s, limit_rad_s, jump_rad
        self.reset()

    def reset(self, r_d_rad_s: float = 0.0, psi_d_rad: float | None = None) -> None:
        self.r_d_rad_s = max(-self.limit_rad_s, min(self.limit_rad_s, r_d_rad_s))
        self._prev = psi_d_rad

    def update(self, psi_d_rad: float, dt_s: float) -> float:
        if self._prev is not None:
            rate = wrap_angle(psi_d_rad - self._prev) / dt_s
            a = dt_s / (self.tau_s + dt_s)
            r_d = self.r_d_rad_s + a * (rate - self.r_d_rad_s)
            self.r_d_rad_s = max(-self.limit_rad_s, min(self.limit_rad_s, r_d))
        self._prev = psi_d_rad
        return self.r_d_rad_s


def decaying(e: float, e_dot: float, tau_s: float) -> bool:
    """True while the error shrinks by itself faster than time constant ``tau_s``.

    ``e e' < -e^2 / tau`` (a transient the proportional and derivative action are already
    closing): conditional integration holds the integrator then, so a step does not charge it;
    at a steady offset (``e' = 0``, a constant disturbance or a constant lag on a ramp) it always
    integrates, so no steady error can remain, however large.
    """
    return e * e_dot < -e * e / tau_s


def sat(x: float) -> float:
    """Saturation ``sat(x) = clip(x, -1, 1)`` (the boundary layer of the sliding mode law)."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
