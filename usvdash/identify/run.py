"""One identification: the manoeuvres (simulator) or a log, the fits, the identified vehicle."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from usvdash.config import Settings, VehicleSettings
from usvdash.identify.fit import fit_surge, fit_yaw, lagged
from usvdash.identify.manoeuvres import speed_step, zigzag
from usvdash.identify.model import Identified
from usvdash.identify.swaymeasured import fit_measured
from usvdash.identify.swayyaw import decimated, fit_sway_yaw

GENTLE_DELTA_FRAC = 0.1
"""The gentle zig-zag's ``T2`` as a share of ``max_n`` (the 10/10 uses half)."""
GENTLE_BOUND_DEG = 5.0
"""The heading that reverses the gentle zig-zag (deg from the initial heading)."""

LOG_COLUMNS = ("t_s", "psi_rad", "r_rad_s", "u_m_s", "thrust_left_n", "thrust_right_n")
"""A telemetry log: one row per control period, these columns (``u_water_m_s`` and
``sway_water_m_s``, a DVL's water track, optional)."""


def rigid_fraction_of(v: VehicleSettings) -> float:
    """``m / (m + m11)`` of the prior settings ``v`` (the surge fit's ``m v r`` term)."""
    return v.mass_kg / (v.mass_kg + v.added_mass_surge_kg)


def _measured(d: dict[str, np.ndarray], key: str) -> bool:
    return key in d and bool(np.all(np.isfinite(d[key])))


def rate_bias(d: dict[str, np.ndarray]) -> float:
    """The gyro's constant bias: its yaw rate integrated over the manoeuvre less the heading's
    change (the heading has no bias; its noise averages out over a minute)."""
    t, psi = d["t"], np.unwrap(d["psi"])
    if t.size < 2 or t[-1] <= t[0]:
        return 0.0
    return float((np.trapezoid(d["r"], t) - (psi[-1] - psi[0])) / (t[-1] - t[0]))


def identify_series(step: dict[str, np.ndarray], zz: dict[str, np.ndarray], lag_s: float,
                    approach_s: float = 15.0, rigid_fraction: float | None = None,
                    use_sway: bool = True, gentle: dict[str, np.ndarray] | None = None
                    ) -> Identified:
    """Fit surge (speed step) and yaw (zig-zag after ``approach_s``, plus the step): the first-order
    Nomoto model, then the second-order sway-yaw model started from it (with the measured
    sway when both series have ``v_water``, unless ``use_sway`` is False:
    ``usvdash.identify.swaymeasured``). ``gentle``: a gentle zig-zag's series (``GENTLE_*``, after
    ``approach_s``), which joins the fit with the measured sway: its small turns show the linear
    yaw damping that the 10/10's turns, dominated by the ``|r| r`` drag, hide."""
    if rigid_fraction is None:
        rigid_fraction = rigid_fraction_of(VehicleSettings())
    series = (step, zz) if gentle is None else (step, zz, gentle)
    t_total = sum(d["t"][-1] - d["t"][0] for d in series)
    bias = sum(rate_bias(d) * (d["t"][-1] - d["t"][0]) for d in series) / max(t_total, 1e-9)
    for d in series:
        d["left"] = lagged(d["t"], d["left"], lag_s)
        d["right"] = lagged(d["t"], d["right"], lag_s)
        d["r"] = d["r"] - bias
    sway = use_sway and all(_measured(d, "v_water") for d in series)
    u = step["u_water"] if _measured(step, "u_water") else step["u"]
    surge = fit_surge(step["t"], step["left"] + step["right"], u,
                      step["v_water"] * step["r"] if sway else None, rigid_fraction)
    m = zz["t"] >= approach_s
    segs = [(zz["t"][m], (zz["left"] + zz["right"])[m], (zz["right"] - zz["left"])[m], zz["r"][m]),
            (step["t"], step["left"] + step["right"], step["right"] - step["left"], step["r"])]
    yaw = fit_yaw(segs)
    uz = zz["u_water"] if _measured(zz, "u_water") else zz["u"]
    speed = float(np.mean(uz[m]))
    if sway:
        extra = []
        if gentle is not None:
            g = gentle["t"] >= approach_s
            ug = gentle["u_water"] if _measured(gentle, "u_water") else gentle["u"]
            extra = [(gentle["t"][g], (gentle["left"] + gentle["right"])[g],
                      (gentle["right"] - gentle["left"])[g], gentle["r"][g], ug[g],
                      gentle["v_water"][g])]
        sway_yaw = fit_measured([(*segs[0], uz[m], zz["v_water"][m]),
                                 decimated((*segs[1], u, step["v_water"]), 5), *extra], speed, yaw)
    else:
        sway_yaw = fit_sway_yaw([(*segs[0], uz[m]), decimated((*segs[1], u), 5)], speed, yaw)
    return Identified(surge, yaw, speed, sway_yaw, rate_bias_rad_s=bias)


def identify_in_sim(settings: Settings, *, seed: int = 0, use_sway: bool = True
                    ) -> tuple[Identified, dict[str, dict[str, np.ndarray]]]:
    """Run the speed step, the zig-zag 10/10 and (``use_sway``) the gentle zig-zag on
    ``settings.simulated_vehicle`` and fit."""
    step = speed_step(settings, seed=seed)
    lag = settings.vehicle.thrusters.lag_s
    u = step["u_water"] if _measured(step, "u_water") else step["u"]
    vr = step["v_water"] * step["r"] if use_sway and _measured(step, "v_water") else None
    rf = rigid_fraction_of(settings.vehicle)
    surge = fit_surge(step["t"], lagged(step["t"], step["left"] + step["right"], lag), u, vr, rf)
    cruise = settings.vehicle.cruise_speed_m_s
    t1 = surge.d1_n_s_m.value * cruise + surge.d2_n_s2_m2.value * cruise * cruise
    zz = zigzag(settings, seed=seed + 1, t1_n=t1)
    gentle = (zigzag(settings, seed=seed + 2, t1_n=t1, delta_frac=GENTLE_DELTA_FRAC,
                     bound_deg=GENTLE_BOUND_DEG) if use_sway else None)  # the sway fit's only
    raw = {"speed_step": {k: v.copy() for k, v in step.items()},
           "zigzag": {k: v.copy() for k, v in zz.items()}}
    if gentle is not None:
        raw["gentle_zigzag"] = {k: v.copy() for k, v in gentle.items()}
    return identify_series(step, zz, settings.vehicle.thrusters.lag_s, rigid_fraction=rf,
                           use_sway=use_sway, gentle=gentle), raw


def read_log(path: Path) -> dict[str, np.ndarray]:
    """A telemetry CSV (``LOG_COLUMNS``) as the series the fits take."""
    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"log '{path}' has no rows")
    missing = [c for c in LOG_COLUMNS if c not in rows[0]]
    if missing:
        raise ValueError(f"log '{path}' lacks column(s) {', '.join(missing)}; needs {', '.join(LOG_COLUMNS)}")
    col = {c: np.array([float(r[c]) for r in rows]) for c in LOG_COLUMNS}
    water = {c: np.array([float(r.get(c) or "nan") for r in rows])
             for c in ("u_water_m_s", "sway_water_m_s")}
    return {"t": col["t_s"], "psi": col["psi_rad"], "r": col["r_rad_s"], "u": col["u_m_s"],
            "u_water": water["u_water_m_s"], "v_water": water["sway_water_m_s"],
            "left": col["thrust_left_n"], "right": col["thrust_right_n"]}
