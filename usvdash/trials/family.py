"""A family of boats: the vehicle settings scaled, for trials and robustness studies on boats the
controllers were not tuned on (``usvdash trial --vehicles family:N:SEED``).

Each boat ``i`` of ``family:N:SEED`` draws from its own child of ``SeedSequence(SEED)``, so boat
``i`` is the same whatever ``N``. Factors on the reference boat (``VehicleSettings()``), uniform:

    mass (rigid + surge/sway added mass) x0.5-3    yaw inertia (Izz + added) x0.5-4
    surge, sway and yaw drag x0.5-2 each            thrust limits (min and max) x0.5-2
    thrust asymmetry a in [-0.1, 0.1]               current 0-0.5 m/s from any direction
    sway-yaw coupling c = kappa c_crit,  kappa in [0, 1.2],  c_crit = d_v d_r / (m U^2)

so up to a fifth of the boats are straight-line unstable at their cruise speed ``U`` (the
linearised sway-yaw subsystem loses stability at ``m c U^2 = d_v d_r``). ``U`` is the reference
1.5 m/s unless the drag at it needs more than 70% of the full forward thrust, in which case it is
the speed that 70% holds.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from usvdash.config import VehicleSettings
from usvdash.errors import ConfigError

PATTERN = re.compile(r"^family:(\d+):(-?\d+)$")


@dataclass(frozen=True)
class FamilyBoat:
    """One sampled boat: its true vehicle settings and the current it meets."""

    index: int
    vehicle: VehicleSettings
    current_m_s: tuple[float, float]
    unstable: bool
    """Straight-line unstable at its cruise speed."""

    @property
    def name(self) -> str:
        return f"b{self.index:03d}"


def parse_vehicles(text: str) -> tuple[int, int]:
    """``"family:N:SEED"`` -> ``(N, SEED)``; ConfigError naming the option otherwise."""
    m = PATTERN.match(text.strip())
    if not m or int(m.group(1)) < 1:
        raise ConfigError(
            f"--vehicles must be 'family:N:SEED' with N >= 1 (e.g. family:200:0), got {text!r}"
        )
    return int(m.group(1)), int(m.group(2))


def _steady_speed(d1: float, d2: float, thrust_n: float) -> float:
    if d2 <= 0:
        return thrust_n / d1
    return (-d1 + math.sqrt(d1 * d1 + 4.0 * d2 * thrust_n)) / (2.0 * d2)


def sample_boat(index: int, seed: int, base: VehicleSettings | None = None) -> FamilyBoat:
    """Boat ``index`` of the family ``seed`` (module docstring)."""
    base = base or VehicleSettings()
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    f_m, f_i, f_du, f_dv, f_dr, f_t = (float(x) for x in rng.uniform(
        [0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [3.0, 4.0, 2.0, 2.0, 2.0, 2.0]))
    asym = float(rng.uniform(-0.1, 0.1))
    kappa = float(rng.uniform(0.0, 1.2))
    c_speed = float(rng.uniform(0.0, 0.5))
    c_dir = float(rng.uniform(0.0, 2.0 * math.pi))
    t = base.thrusters
    thrusters = t.model_copy(update={"min_n": t.min_n * f_t, "max_n": t.max_n * f_t,
                                     "asymmetry": asym})
    du1, du2 = base.surge_drag_lin_n_s_m * f_du, base.surge_drag_quad_n_s2_m2 * f_du
    cruise = min(base.cruise_speed_m_s, _steady_speed(du1, du2, 0.7 * 2.0 * thrusters.max_n))
    mass = base.mass_kg * f_m
    d_v, d_r = base.sway_drag_lin_n_s_m * f_dv, base.yaw_drag_lin_n_m_s * f_dr
    c_crit = d_v * d_r / (mass * cruise * cruise)
    vehicle = base.model_copy(update={
        "mass_kg": mass,
        "added_mass_surge_kg": base.added_mass_surge_kg * f_m,
        "added_mass_sway_kg": base.added_mass_sway_kg * f_m,
        "izz_kg_m2": base.izz_kg_m2 * f_i,
        "added_mass_yaw_kg_m2": base.added_mass_yaw_kg_m2 * f_i,
        "surge_drag_lin_n_s_m": du1,
        "surge_drag_quad_n_s2_m2": du2,
        "sway_drag_lin_n_s_m": d_v,
        "sway_drag_quad_n_s2_m2": base.sway_drag_quad_n_s2_m2 * f_dv,
        "yaw_drag_lin_n_m_s": d_r,
        "yaw_drag_quad_n_m_s2": base.yaw_drag_quad_n_m_s2 * f_dr,
        "yaw_sway_coupling_kg": kappa * c_crit,
        "cruise_speed_m_s": cruise,
        "thrusters": thrusters,
    })
    current = (c_speed * math.cos(c_dir), c_speed * math.sin(c_dir))
    return FamilyBoat(index, VehicleSettings.model_validate(vehicle.model_dump()), current,
                      kappa > 1.0)


def model_of(boat: FamilyBoat) -> VehicleSettings:
    """What the controllers are told: the true boat without its (unknowable) thrust mismatch."""
    v = boat.vehicle
    return v.model_copy(update={"thrusters": v.thrusters.model_copy(update={"asymmetry": 0.0})})


def sample_family(n: int, seed: int, base: VehicleSettings | None = None) -> list[FamilyBoat]:
    """Boats ``0..n-1`` of the family ``seed``."""
    return [sample_boat(i, seed, base) for i in range(n)]
