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
- clearance: the true gap between the USV's hull rectangle (length x beam) and the target's hull,
  each static obstacle (buoy circle, moored hull, pier box) and each other vessel's hull, every
  control step. ``min_clearance_m``: the least over all of them, the target included;
  ``min_clearance_obstacles_m``: over obstacles and vessels only (NaN without any).
- collisions: contact episodes (clearance <= 0: a run of steps in contact counts once), summed
  over the target, every obstacle and every vessel.
- rule violations (COLREG, from the truth; at most one per encounter vessel, summed), by the
  USV's role against that vessel (``meta_vessel_rules``):
  - ``head-on`` (rule 14, both alter to starboard): the vessel must pass down the USV's port side:
    a violation when, as the vessel comes abeam (its x in the USV's body frame turns from > 0 to
    <= 0), it lies on the starboard side (y < 0);
  - ``crossing-give-way`` (rules 15, 16): the USV must not cross ahead of the vessel's bow: a
    violation when the USV crosses the vessel's course line (its y in the vessel's frame changes
    sign) at 0 < x <= ``CROSS_AHEAD_M`` ahead of the vessel;
  - ``overtaking`` (rule 13, keep clear): a violation when the clearance to it falls below the
    set clearance (``meta_clearance_m``, ``pipeline.avoidance.clearance_m``);
  - ``crossing-stand-on`` and ``overtaken`` (rule 17: stand on, act only to avoid collision): a
    violation only on contact;
  - and contact with the vessel is a violation whatever the role.
- time avoiding: time the avoidance layer changed the follow setpoint (``ctl_avoid``), s.
- rule matches: 1 when the avoidance layer took a COLREG decision during the run and the decision
  of every encounter is the scenario's expected rule (``meta_vessel_rules``), else 0; NaN without
  an encounter. An encounter is a stretch of named rules (gaps under ``ENCOUNTER_GAP_S`` joined);
  its decision is the first rule named for ``RULE_SETTLE_S`` on end: the decision COLREG asks for
  is taken once, and a stretch where no rule lasts that long (a track born for a scan or two) is
  no encounter (unless no stretch of the run has a settled rule: then each one's first rule).
- in view at the end: % of the frames of the last ``end_s`` (10 s) with the target in view.
- following at the end: 1 when the run ends with the camera's track steering (guidance's last
  mode ``track``, the supervisor's last mode ``auto``), else 0: the target was re-acquired after
  every detour and loss.
- range-sensor time: time the supervisor let guidance follow the LiDAR's track of the target
  while the camera had lost it (gate mode ``range``), s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvdash.trials.runner import GATE_MODES, MODES, RULES, VERDICTS, VIS_CODES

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
    "min_clearance_m": "m",
    "min_clearance_obstacles_m": "m",
    "collisions": "count",
    "rule_violations": "count",
    "time_avoiding_s": "s",
    "rule_matches": "0/1",
    "in_view_end_pct": "%",
    "following_end": "0/1",
    "range_follow_time_s": "s",
    "box_on_target_pct": "%",
    "false_loss_pct": "%",
    "missed_loss_pct": "%",
    "steered_off_target_s": "s",
}
"""Every metric a run reports, with its unit (the CSV and report use this order)."""


CROSS_AHEAD_M = 30.0
"""How far ahead of a vessel's bow crossing its course line counts as crossing ahead (m)."""


def contact_episodes(clear_m: np.ndarray) -> int:
    """Runs of consecutive samples with clearance <= 0 (each run counts once)."""
    touch = np.asarray(clear_m) <= 0.0
    return int(touch[0]) + int(np.sum(~touch[:-1] & touch[1:])) if len(touch) else 0


def rule_violated(rule: str, usv_xy_psi: tuple[np.ndarray, np.ndarray, np.ndarray],
                  vessel_xy_psi: tuple[np.ndarray, np.ndarray, np.ndarray], clear_m: np.ndarray,
                  clearance_m: float) -> bool:
    """Whether the USV broke its role ``rule`` against one vessel (definitions above)."""
    if np.any(clear_m <= 0.0):
        return True
    ux, uy, upsi = usv_xy_psi
    vx, vy, vpsi = vessel_xy_psi
    if rule == "head-on":
        dx, dy = vx - ux, vy - uy  # the vessel in the USV's body frame
        bx = np.cos(upsi) * dx + np.sin(upsi) * dy
        by = -np.sin(upsi) * dx + np.cos(upsi) * dy
        abeam = np.nonzero((bx[:-1] > 0) & (bx[1:] <= 0))[0] + 1
        return bool(np.any(by[abeam] < 0))
    if rule == "crossing-give-way":
        dx, dy = ux - vx, uy - vy  # the USV in the vessel's frame
        ax = np.cos(vpsi) * dx + np.sin(vpsi) * dy
        ay = -np.sin(vpsi) * dx + np.cos(vpsi) * dy
        cross = np.nonzero(np.sign(ay[:-1]) * np.sign(ay[1:]) < 0)[0] + 1
        return bool(np.any((ax[cross] > 0) & (ax[cross] <= CROSS_AHEAD_M)))
    if rule == "overtaking":
        return bool(np.any(clear_m < clearance_m))
    return False  # stand-on, overtaken: contact only (checked above)


def _clearance_metrics(series: dict[str, np.ndarray]) -> dict[str, float]:
    if "ctl_clear_target" not in series:  # a run file from before clearances were recorded
        return {"min_clearance_m": math.nan, "min_clearance_obstacles_m": math.nan,
                "collisions": math.nan, "rule_violations": math.nan}
    target = series["ctl_clear_target"]
    n = len(target)
    others = np.hstack([series["ctl_clear_obstacles"].reshape(n, -1), series["ctl_clear_vessels"].reshape(n, -1)])
    least_other = float(others.min()) if others.size else math.nan
    least = float(target.min()) if not others.size else min(float(target.min()), least_other)
    collisions = contact_episodes(target) + sum(contact_episodes(others[:, j]) for j in range(others.shape[1]))
    usv = (series["ctl_x"], series["ctl_y"], series["ctl_psi"])
    clearance_m = float(series.get("meta_clearance_m", np.asarray(2.0)))
    violations = 0
    for j, rule in enumerate(series.get("meta_vessel_rules", np.asarray([], dtype=np.str_))):
        if not rule:
            continue  # a vessel that is no encounter of the scenario: its contact is a collision only
        vessel = (series["ctl_vessel_x"][:, j], series["ctl_vessel_y"][:, j], series["ctl_vessel_psi"][:, j])
        violations += rule_violated(str(rule), usv, vessel, series["ctl_clear_vessels"][:, j], clearance_m)
    return {"min_clearance_m": least, "min_clearance_obstacles_m": least_other,
            "collisions": float(collisions), "rule_violations": float(violations)}


ENCOUNTER_GAP_S = 5.0
"""No rule named for less than this (s) is still the same encounter (a track re-born, a scan missed)."""
RULE_SETTLE_S = 1.0
"""A rule named this long (s) on end is the encounter's decision."""


def encounter_decisions(t_s: np.ndarray, rule: np.ndarray) -> list[str]:
    """The COLREG decision of each encounter in a ``ctl_rule`` series (index in ``RULES``, -1 none)."""
    code = np.asarray(rule).astype(int)
    t = np.asarray(t_s, float)
    on = np.flatnonzero(code >= 0)
    if on.size == 0:
        return []
    # encounters: named periods whose gaps are shorter than ENCOUNTER_GAP_S
    breaks = np.flatnonzero(np.diff(t[on]) > ENCOUNTER_GAP_S) + 1
    settled: list[str] = []
    first: list[str] = []
    for idx in np.split(on, breaks):
        seg = code[idx[0]:idx[-1] + 1]
        ts = t[idx[0]:idx[-1] + 1]
        starts = np.r_[0, np.flatnonzero(np.diff(seg)) + 1]
        ends = np.r_[starts[1:], len(seg)]
        decision = next((int(seg[a]) for a, b in zip(starts, ends, strict=True)
                         if seg[a] >= 0 and ts[b - 1] - ts[a] >= RULE_SETTLE_S - 1e-9), None)
        first.append(RULES[int(seg[0])])
        if decision is not None:
            settled.append(RULES[decision])
    return settled or first


def _verdict_metrics(series: dict[str, np.ndarray], dt_cam: float) -> dict[str, float]:
    """How right the perception verdict was, per camera frame, against the tracker box's IoU with the
    truth: the box on the target (IoU > 0.5) in % of frames with the target in view; of those, the
    share called ``lost`` (a false loss); of the frames with the box off the target (IoU < 0.1, the
    target out of view included), the share still called ``tracking`` (a missed loss); and the time
    guidance steered on such a box (mode ``track``, verdict ``tracking`` or ``doubtful``)."""
    if "cam_iou" not in series or not len(series["cam_iou"]):  # a run file from before the metric
        return dict.fromkeys(("box_on_target_pct", "false_loss_pct", "missed_loss_pct", "steered_off_target_s"),
                             math.nan)
    iou, vis, verdict = series["cam_iou"], series["cam_vis"], series["cam_verdict"]
    on, off, in_view = iou > 0.5, iou < 0.1, vis != VIS_CODES["out_of_view"]

    def share(hit: np.ndarray, among: np.ndarray) -> float:
        return float(np.mean(hit[among]) * 100.0) if among.any() else math.nan

    steering = (series["cam_mode"] == MODES.index("track")) & np.isin(
        verdict, [VERDICTS.index("tracking"), VERDICTS.index("doubtful")])
    return {"box_on_target_pct": share(on, in_view),
            "false_loss_pct": share(verdict == VERDICTS.index("lost"), on),
            "missed_loss_pct": share(verdict == VERDICTS.index("tracking"), off),
            "steered_off_target_s": float(np.sum(steering & off) * dt_cam)}


def _avoidance_metrics(series: dict[str, np.ndarray], dt_c: float, end_s: float) -> dict[str, float]:
    cam_t, vis = series["cam_t"], series["cam_vis"]
    end = cam_t >= (cam_t[-1] - end_s) if len(cam_t) else np.zeros(0, bool)
    in_view_end = float(np.mean(vis[end] != VIS_CODES["out_of_view"]) * 100.0) if end.any() else math.nan
    gate, modes = series.get("ctl_gate", np.zeros(0)), series.get("cam_mode", np.zeros(0))
    following = float(len(gate) > 0 and len(modes) > 0 and gate[-1] == GATE_MODES.index("auto")
                      and modes[-1] == MODES.index("track"))
    end = {"in_view_end_pct": in_view_end, "following_end": following,
           "range_follow_time_s": float(np.sum(gate == GATE_MODES.index("range")) * dt_c)}
    if "ctl_avoid" not in series:  # a run file from before the avoidance layer
        return {"time_avoiding_s": math.nan, "rule_matches": math.nan, **end}
    expected = {str(r) for r in series.get("meta_vessel_rules", np.asarray([], dtype=np.str_)) if r}
    named = set(encounter_decisions(series["ctl_t"], series["ctl_rule"]))
    matches = math.nan if not expected else float(bool(named) and named <= expected)
    return {"time_avoiding_s": float(series["ctl_avoid"].sum() * dt_c), "rule_matches": matches, **end}


@dataclass(frozen=True)
class MetricOptions:
    lock_s: float = 20.0
    settle_floor_m: float = 0.25
    settle_hold_s: float = 5.0
    end_s: float = 10.0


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
        **_clearance_metrics(series),
        **_avoidance_metrics(series, dt_c, o.end_s),
        **_verdict_metrics(series, dt_cam),
    }
