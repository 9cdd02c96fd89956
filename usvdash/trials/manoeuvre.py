"""Standard manoeuvres in the simulator, through the world backend: a heading step, a zig-zag, a
speed step. Only the boat, its sensors, one controller and the mixer run (no camera, no tracker,
no supervisor), so one manoeuvre of a minute takes a fraction of a second.

The world is the one ``usvdash.live.build_backend`` builds (the simulator: the true boat is
``sim.vehicle``, the controllers' model ``vehicle``); the controller reads the navigation
source (IMU, DVL with noise) and errors are measured on the truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from usvdash.config import Settings, VehicleSettings
from usvdash.control import Mixer, make_controller
from usvdash.types import Setpoint, Thrust, wrap_angle

CONTROL_DT_S = 0.02


def calm_settings(true_vehicle: VehicleSettings, model: VehicleSettings,
                  current_m_s: tuple[float, float], *, seed: int = 0) -> Settings:
    """Settings for a manoeuvre: calm sea, no wind, the given current, boats as given."""
    s = Settings()
    sim = s.sim.model_copy(update={
        "seed": seed,
        "vehicle": true_vehicle,
        "sea": s.sim.sea.model_copy(update={"state": "calm", "current_m_s": current_m_s}),
    })
    return s.model_copy(update={"sim": sim, "vehicle": model})


@dataclass(frozen=True)
class StepResult:
    """A heading step: error measures on the true heading, from the step on."""

    iae_rad_s: float
    settling_s: float
    """Last time the error was outside 2% of the step (inf: still outside at the end)."""
    overshoot_pct: float
    final_error_rad: float
    """Mean error over the last 3 s."""

    @property
    def ok(self) -> bool:
        """Settled (2%) within 15 s with overshoot <= 10%."""
        return self.settling_s <= 15.0 and self.overshoot_pct <= 10.0


class _Run:
    """One boat in the backend with a controller and the mixer, stepped at 50 Hz."""

    def __init__(self, settings: Settings, controller: str | None, gains: dict[str, float],
                 seed: int) -> None:
        from usvdash.live import build_backend

        self.backend: Any = build_backend(settings, seed=seed, render=False)
        v = settings.vehicle
        self.ctrl = (make_controller(controller, vehicle=v, thrusters=v.thrusters, **gains)
                     if controller else None)
        self.mixer = Mixer.from_settings(v.thrusters)

    def step(self, setpoint: Setpoint | None, thrust: Thrust | None = None) -> Thrust:
        b = self.backend
        if thrust is None:
            assert self.ctrl is not None and setpoint is not None
            nav = b.nav.read(b.now_s())
            thrust = self.mixer.mix(self.ctrl.step(nav.vehicle_state(), setpoint, CONTROL_DT_S))
        b.advance(thrust, CONTROL_DT_S)
        return thrust

    @property
    def truth(self) -> Any:
        return self.backend.world.usv

    def close(self) -> None:
        self.backend.close()


def heading_step(settings: Settings, controller: str, *, step_rad: float = math.radians(30.0),
                 pre_s: float = 20.0, post_s: float = 30.0, seed: int = 0,
                 gains: dict[str, float] | None = None) -> StepResult:
    """Hold heading 0 at cruise for ``pre_s``, then ask for ``step_rad``; errors on the truth."""
    run = _Run(settings, controller, gains or {}, seed)
    u = settings.vehicle.cruise_speed_m_s
    n_pre, n_post = int(round(pre_s / CONTROL_DT_S)), int(round(post_s / CONTROL_DT_S))
    try:
        for _ in range(n_pre):
            run.step(Setpoint(0.0, u))
        err = np.empty(n_post)
        for k in range(n_post):
            run.step(Setpoint(step_rad, u))
            err[k] = wrap_angle(step_rad - run.truth.psi_rad)
    finally:
        run.close()
    return step_metrics(err, step_rad, CONTROL_DT_S)


def step_metrics(err: np.ndarray, step_rad: float, dt_s: float) -> StepResult:
    """IAE, 2% settling time, overshoot (% of the step) and final error of a step's error series."""
    if not np.all(np.isfinite(err)):
        return StepResult(math.inf, math.inf, math.inf, math.inf)
    band = 0.02 * abs(step_rad)
    outside = np.nonzero(np.abs(err) > band)[0]
    n3 = max(1, int(round(3.0 / dt_s)))
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] >= err.size - n3:
        settling = math.inf
    else:
        settling = float(outside[-1] + 1) * dt_s
    overshoot = max(0.0, float(-np.min(err * math.copysign(1.0, step_rad)))) / abs(step_rad) * 100
    return StepResult(float(np.sum(np.abs(err)) * dt_s), settling, overshoot,
                      float(np.mean(err[-n3:])))


def open_loop(settings: Settings, thrust_at: Callable[[float, Any], Thrust], duration_s: float,
              *, seed: int = 0) -> dict[str, np.ndarray]:
    """Drive the boat with ``thrust_at(t_s, nav)`` (commanded per side); the navigation's series
    (``u_water``, ``v_water``: the DVL's water track, NaN where the navigation has none)."""
    run = _Run(settings, None, {}, seed)
    n = int(round(duration_s / CONTROL_DT_S))
    cols = {k: np.empty(n) for k in ("t", "psi", "r", "u", "u_water", "v_water", "left", "right")}
    try:
        b = run.backend
        for k in range(n):
            nav = b.nav.read(b.now_s())
            thrust = thrust_at(nav.t_s, nav)
            row = (nav.t_s, nav.psi_rad, nav.r_rad_s, nav.u_m_s,
                   nav.stw_m_s if nav.stw_m_s is not None else math.nan,
                   nav.sway_water_m_s if nav.sway_water_m_s is not None else math.nan,
                   thrust.left_n, thrust.right_n)
            for key, value in zip(cols, row, strict=True):
                cols[key][k] = value
            run.step(None, thrust)
    finally:
        run.close()
    return cols
