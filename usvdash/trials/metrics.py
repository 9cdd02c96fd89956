"""Control metrics of one closed-loop run, from its time series (REFERENCE.md 4).

All errors are measured on the truth, so trackers and controllers are compared on the same
footing. With ``e(t)`` a signal sampled every ``dt``:

    IAE = sum |e| dt,   ISE = sum e^2 dt,   ITAE = sum t |e| dt

- heading error: the true line-of-sight bearing of the target off the bow (rad), control rate.
- pixel error: x of the true box centre minus the principal point (px), camera frames with a box.
- range error ``d - d*``: RMS over ``t >= lock_s`` (default 20 s: after the approach).
- settling time: first ``t`` after which ``|d - d*|`` stays inside the 2% band of the initial
  error (floored at ``settle_floor_m``, the sensor/wave noise) for ``settle_hold_s``; NaN if never.
- overshoot: how far the range passes the stand-off against the initial error, in % of it.
- thrust total variation ``sum |T_L[k+1] - T_L[k]| + |T_R[k+1] - T_R[k]|`` (N, smoothness);
  energy ``sum (|T_L| + |T_R|) dt`` (N s); time saturated: time the mixer clipped a demand (s).
- in view: % of frames whose visibility is not ``out_of_view``; fully visible: % ``visible``.
- track losses: track -> not-track transitions of guidance; longest loss (s).
- supervisor holds and losses: how often the supervisor held the boat (zero thrust on a lost track,
  after ``safety.coast_s``) and how often the loss verdict said "lost"; hold time (s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvdash.trials.runner import GATE_MODES, VIS_CODES

METRIC_UNITS: dict[str, str] = {
    "heading_iae_rad_s": "rad s",
    "heading_ise_rad2_s": "rad^2 s",
    "heading_itae_rad_s2": "rad s^2",
    "pixel_iae_px_s": "px s",
    "pixel_ise_px2_s": "px^2 s",
    "pixel_itae_px_s2": "px s^2",
    "range_rms_m": "m",
    "settling_time_s": "s",
    "overshoot_pct": "%",
    "thrust_tv_n": "N",
    "energy_n_s": "N s",
    "time_saturated_s": "s",
    "in_view_pct": "%",
    "fully_visible_pct": "%",
    "track_losses": "count",
    "max_loss_s": "s",
    "min_distance_m": "m",
    "faults": "steps",
    "holds": "count",
    "supervisor_losses": "count",
    "hold_time_s": "s",
}
"""Every metric a run reports, with its unit (the CSV and report use this order)."""


@dataclass(frozen=True)
class MetricOptions:
    lock_s: float = 20.0
    settle_floor_m: float = 0.25
    settle_hold_s: float = 5.0


def _integrals(t: np.ndarray, e: np.ndarray, dt: float) -> tuple[float, float, float]:
    a = np.abs(e)
    return float(a.sum() * dt), float((e * e).sum() * dt), float((t * a).sum() * dt)


def settling_time(t: np.ndarray, err: np.ndarray, band: float, hold_s: float) -> float:
    """First time after which ``|err| <= band`` holds for ``hold_s`` (NaN if it never does)."""
    inside = np.abs(err) <= band
    if len(t) < 2:
        return math.nan
    dt = float(t[1] - t[0])
    need = max(1, int(round(hold_s / dt)))
    run = 0
    for i, ok in enumerate(inside):
        run = run + 1 if ok else 0
        if run >= need:
            return float(t[i - need + 1])
    return math.nan


def overshoot_pct(err: np.ndarray) -> float:
    e0 = float(err[0])
    if e0 == 0:
        return 0.0
    passed = -np.sign(e0) * err  # > 0 once the range is past the stand-off
    return float(max(0.0, passed.max()) / abs(e0) * 100.0)


def compute_metrics(series: dict[str, np.ndarray], opts: MetricOptions | None = None) -> dict[str, float]:
    """The metrics of ``METRIC_UNITS`` for one run's series (``runner.run_one``)."""
    o = opts or MetricOptions()
    d_star = float(series["meta_standoff_m"])
    dt_c, dt_cam = float(series["meta_ctl_dt_s"]), float(series["meta_cam_dt_s"])
    t = series["ctl_t"]
    dx, dy = series["ctl_tx"] - series["ctl_x"], series["ctl_ty"] - series["ctl_y"]
    dist = np.hypot(dx, dy)
    los = np.arctan2(dy, dx) - series["ctl_psi"]
    heading_err = np.arctan2(np.sin(los), np.cos(los))
    range_err = dist - d_star
    h_iae, h_ise, h_itae = _integrals(t, heading_err, dt_c)

    cam_t, px = series["cam_t"], series["cam_px"]
    has = np.isfinite(px)
    p_iae, p_ise, p_itae = _integrals(cam_t[has], px[has], dt_cam)

    after = t >= o.lock_s
    rms = float(np.sqrt(np.mean(range_err[after] ** 2))) if after.any() else math.nan
    band = max(0.02 * abs(float(range_err[0])), o.settle_floor_m)

    left, right = series["ctl_left"], series["ctl_right"]
    tv = float(np.abs(np.diff(left)).sum() + np.abs(np.diff(right)).sum())
    energy = float((np.abs(left) + np.abs(right)).sum() * dt_c)

    vis, mode = series["cam_vis"], series["cam_mode"]
    tracking = mode == 0
    losses = int(np.sum(tracking[:-1] & ~tracking[1:]))
    longest = run = 0
    for ok in tracking:
        run = 0 if ok else run + 1
        longest = max(longest, run)
    return {
        "heading_iae_rad_s": h_iae,
        "heading_ise_rad2_s": h_ise,
        "heading_itae_rad_s2": h_itae,
        "pixel_iae_px_s": p_iae,
        "pixel_ise_px2_s": p_ise,
        "pixel_itae_px_s2": p_itae,
        "range_rms_m": rms,
        "settling_time_s": settling_time(t, range_err, band, o.settle_hold_s),
        "overshoot_pct": overshoot_pct(range_err),
        "thrust_tv_n": tv,
        "energy_n_s": energy,
        "time_saturated_s": float(series["ctl_sat"].sum() * dt_c),
        "in_view_pct": float(np.mean(vis != VIS_CODES["out_of_view"]) * 100.0),
        "fully_visible_pct": float(np.mean(vis == VIS_CODES["visible"]) * 100.0),
        "track_losses": float(losses),
        "max_loss_s": float(longest * dt_cam),
        "min_distance_m": float(dist.min()),
        "faults": float(series["ctl_fault"].sum()),
        "holds": float(series.get("meta_holds", np.asarray(0.0))),
        "supervisor_losses": float(series.get("meta_losses", np.asarray(0.0))),
        "hold_time_s": float(np.sum(series["ctl_gate"] == GATE_MODES.index("hold")) * dt_c)
        if "ctl_gate" in series else 0.0,
    }
