"""Robustness over a family of boats: a 30 deg heading step at cruise speed in current, per controller.

    python -m usvdash.trials.robustness --boats 200 --seed 0 [--workers 2] [--out robust.json]
    python -m usvdash.trials.robustness --identified [--no-sway] ...   # gains from usvdash identify
    python -m usvdash.trials.robustness --tables robust.json           # the tables of a saved run
    python -m usvdash.trials.robustness --boats 40 --controllers lqr  # one law, a small study

Each boat of ``family:N:SEED`` (``usvdash.trials.family``) is given to the controllers as it
truly is (derived gains: the model is the true vehicle, less the thrust asymmetry, which no model
knows), holds heading 0 at its cruise speed for 20 s in its current, then is asked for +30 deg.
Measured on the true heading from the step on (30 s): IAE, the 2% settling time, overshoot, the
final error (mean of the last 3 s). A boat passes when it settles within 15 s with overshoot
<= 10%. Prints (and writes) the table: share passing, median IAE, worst |final error|.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import statistics
import sys
from functools import partial
from pathlib import Path
from typing import Any

from usvdash.config import VehicleSettings
from usvdash.trials.family import FamilyBoat, model_of, sample_family
from usvdash.trials.manoeuvre import calm_settings, heading_step

CONTROLLERS = ("pid", "smc", "lqr")


def identified_model(boat: FamilyBoat, sway: bool = True) -> tuple[VehicleSettings, dict[str, float]]:
    """The boat as ``usvdash identify`` sees it: zig-zag + speed step, fitted on a prior that
    knows only the thrusters' data sheet (limits, lag) and the cruise speed (``sway``: with the
    DVL's measured sway; False: from ``r`` alone). Errors in % of the truth
    (``usvdash.identify.model.true_parameters``, windage included; ``*~hull``: of the hull alone)."""
    from usvdash.identify.model import identified_vehicle, true_parameters
    from usvdash.identify.run import identify_in_sim

    true = model_of(boat)
    prior = VehicleSettings(thrusters=true.thrusters, cruise_speed_m_s=true.cruise_speed_m_s)
    fit, _ = identify_in_sim(calm_settings(boat.vehicle, prior, boat.current_m_s, seed=boat.index),
                             seed=boat.index, use_sway=sway)
    vehicle = identified_vehicle(fit, prior)
    truth = true_parameters(boat.vehicle, fit.speed_m_s)
    est = {"m_kg": fit.surge.m_kg.value, "d1_n_s_m": fit.surge.d1_n_s_m.value,
           "d2_n_s2_m2": fit.surge.d2_n_s2_m2.value}
    first = {"k_rad_s_n": fit.yaw.k_rad_s_n.value, "t_s": fit.yaw.t_s.value,
             "n_s_rad": fit.yaw.n_s_rad.value}
    est.update({f"{k}@1": v for k, v in first.items()})
    truth.update({f"{k}@1": truth[k] for k in first})
    sy = fit.sway_yaw
    if sy is not None:
        est.update({"k_rad_s_n": sy.k_rad_s_n, "t_s": sy.t_s, "n_s_rad": sy.n_s_rad,
                    "b_rad_s2_n": sy.b_rad_s2_n.value, "a11_1_s": sy.a11_1_s.value,
                    "a22_1_s": sy.a22_1_s.value, "g_1_s2": sy.g_1_s2.value,
                    "beta_1_rad": sy.beta_1_rad.value})
        if sy.sway is not None:
            est.update({"kv_1_m": sy.sway.kv_1_m.value, "mass_ratio": sy.sway.mass_ratio.value,
                        "c_over_i_1_m2": sy.sway.c_over_i_1_m2.value})
    est["k_over_t_rad_s2_n"] = est.get("k_rad_s_n", first["k_rad_s_n"]) / est.get("t_s", first["t_s"])
    est["asymmetry"] = (sy.asymmetry if sy is not None else fit.yaw.asymmetry).value
    errors = {k: (v - truth[k]) / abs(truth[k]) * 100.0 for k, v in est.items()
              if truth[k] and k != "asymmetry"}
    errors["asymmetry_abs"] = est["asymmetry"] - truth["asymmetry"]
    hull = true_parameters(boat.vehicle, fit.speed_m_s, windage=False)
    errors.update({f"{k}~hull": (est[k] - hull[k]) / abs(hull[k]) * 100.0
                   for k in ("d2_n_s2_m2", "k_rad_s_n", "t_s") if k in est and hull[k]})
    if sy is not None:  # det = a11 a22 - g, in % of a11 a22: finite through the stability boundary
        scale = truth["a11_1_s"] * truth["a22_1_s"]
        errors["det_pct_of_a11_a22"] = (sy.det_1_s2 - (scale - truth["g_1_s2"])) / scale * 100.0
    model = vehicle.model_copy(update={
        "thrusters": vehicle.thrusters.model_copy(update={"asymmetry": 0.0})})
    return model, errors


def run_boat(boat: FamilyBoat, identified: bool = False, sway: bool = True,
             controllers: tuple[str, ...] = CONTROLLERS) -> dict[str, Any]:
    """Each controller's heading step on one boat (model: the truth, or identified)."""
    errors = None
    model = model_of(boat)
    if identified:
        model, errors = identified_model(boat, sway)
    settings = calm_settings(boat.vehicle, model, boat.current_m_s, seed=boat.index)
    out: dict[str, Any] = {"boat": boat.index, "unstable": boat.unstable,
                           "kappa": _kappa(boat.vehicle),
                           "asymmetry": boat.vehicle.thrusters.asymmetry,
                           "ident_error_pct": errors}
    for name in controllers:
        r = heading_step(settings, name, seed=boat.index)
        out[name] = {"iae_rad_s": r.iae_rad_s, "settling_s": r.settling_s,
                     "overshoot_pct": r.overshoot_pct, "final_error_rad": r.final_error_rad,
                     "ok": r.ok}
    return out


def _kappa(v: VehicleSettings) -> float:
    """``c / c_crit`` at cruise (``usvdash.trials.family``)."""
    u = v.cruise_speed_m_s
    c_crit = v.sway_drag_lin_n_s_m * v.yaw_drag_lin_n_m_s / (v.mass_kg * u * u)
    return v.yaw_sway_coupling_kg / c_crit


def table(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per controller: share passing (%), median IAE, worst |final error| (deg), and counts."""
    result = {}
    for name in (c for c in CONTROLLERS if c in rows[0]):
        rs = [r[name] for r in rows]
        finals = [abs(x["final_error_rad"]) for x in rs]
        result[name] = {
            "boats": len(rs),
            "pass_pct": 100.0 * sum(x["ok"] for x in rs) / len(rs),
            "median_iae_rad_s": statistics.median(x["iae_rad_s"] for x in rs),
            "worst_final_error_deg": math.degrees(max(finals)),
            "pass_pct_unstable": (100.0 * sum(r[name]["ok"] for r in rows if r["unstable"])
                                  / max(1, sum(r["unstable"] for r in rows))),
        }
    return result


def markdown(summary: dict[str, dict[str, float]], label: str) -> str:
    lines = [f"| controller ({label}) | settle 2% <= 15 s, overshoot <= 10% | median IAE (rad s) |"
             " worst final error (deg) | pass, unstable hulls |", "|---|---|---|---|---|"]
    for name, s in summary.items():
        lines.append(f"| {name} | {s['pass_pct']:.1f}% of {s['boats']} | {s['median_iae_rad_s']:.3f} |"
                     f" {s['worst_final_error_deg']:.3f} | {s['pass_pct_unstable']:.0f}% |")
    return "\n".join(lines)


IDENT_ROWS = (("m_kg", "surge inertia `m`"), ("d1_n_s_m", "surge drag `d1`"),
              ("d2_n_s2_m2", "surge drag `d2`"), ("b_rad_s2_n", "`b = l / I`"),
              ("a22_1_s", "`a22 = d_r / I`"), ("beta_1_rad", "`beta = d_r2 / I`"),
              ("a11_1_s", "`a11 = d_v / m22`"), ("g_1_s2", "`g` (coupling)"),
              ("k_rad_s_n", "Nomoto `K`"), ("t_s", "Nomoto `T`"), ("k_over_t_rad_s2_n", "`K / T`"),
              ("k_rad_s_n~hull", "`K`, hull-only truth"), ("t_s~hull", "`T`, hull-only truth"),
              ("k_rad_s_n@1", "`K`, first-order fit"), ("t_s@1", "`T`, first-order fit"))


def ident_markdown(rows: list[dict[str, Any]]) -> str:
    """Share of boats with each identified parameter within 10% (median |error|), by group."""
    groups = {"all": rows, "stable": [r for r in rows if not r["unstable"]],
              "unstable": [r for r in rows if r["unstable"]],
              "kappa 0-0.25": [r for r in rows if r["kappa"] < 0.25],
              "0.25-0.5": [r for r in rows if 0.25 <= r["kappa"] < 0.5],
              "0.5-0.9": [r for r in rows if 0.5 <= r["kappa"] < 0.9],
              "0.9-1.1": [r for r in rows if 0.9 <= r["kappa"] < 1.1],
              "1.1-1.2": [r for r in rows if r["kappa"] >= 1.1]}
    lines = ["| parameter | " + " | ".join(f"{g} ({len(rs)})" for g, rs in groups.items()) + " |",
             "|---" * (len(groups) + 1) + "|"]
    for key, label in IDENT_ROWS + (("det_pct_of_a11_a22", "`det` (% of `a11 a22`)"),):
        cells = []
        for rs in groups.values():
            errs = [abs(r["ident_error_pct"][key]) for r in rs if key in (r["ident_error_pct"] or {})]
            cells.append(f"{100 * sum(e <= 10 for e in errs) / len(errs):.0f} % ({statistics.median(errs):.1f} %)"
                         if errs else "")
        if any(cells):
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    asym = [abs(r["ident_error_pct"]["asymmetry_abs"]) for r in rows]
    lines.append(f"\nthrust mismatch `a`: {100 * sum(a <= 0.01 for a in asym) / len(asym):.0f} % within 0.01"
                 f" (median {statistics.median(asym):.4f})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--boats", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--identified", action="store_true",
                   help="identify each boat first (usvdash identify) and derive the gains from that")
    p.add_argument("--no-sway", action="store_true",
                   help="with --identified: fit from r alone (ignore the DVL's measured sway)")
    p.add_argument("--controllers", default=",".join(CONTROLLERS),
                   help="comma-separated, of " + ", ".join(CONTROLLERS))
    p.add_argument("--out", default=None, help="write the per-boat rows and the table (JSON)")
    p.add_argument("--tables", default=None, metavar="FILE",
                   help="print the tables of an earlier --out file (runs nothing)")
    args = p.parse_args(argv)
    if args.tables:
        doc = json.loads(Path(args.tables).read_text())
        rows = doc["rows"]
        ident = rows[0]["ident_error_pct"] is not None
        print(markdown(table(rows), "identified, then derived" if ident else "derived gains"))
        if ident:
            print(ident_markdown(rows))
        return 0
    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown or not controllers:
        p.error(f"--controllers must name some of {', '.join(CONTROLLERS)}, got {args.controllers!r}")
    boats = sample_family(args.boats, args.seed)
    job = partial(run_boat, identified=args.identified, sway=not args.no_sway,
                  controllers=controllers)
    if args.workers > 1:
        with cf.ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(job, boats, chunksize=4))
    else:
        rows = [job(b) for b in boats]
    summary = table(rows)
    print(markdown(summary, "identified, then derived" if args.identified else "derived gains"))
    if args.identified:
        print(ident_markdown(rows))
    if args.out:
        Path(args.out).write_text(json.dumps({"family": f"family:{args.boats}:{args.seed}",
                                              "summary": summary, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
