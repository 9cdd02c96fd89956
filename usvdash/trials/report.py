"""metrics.json, metrics.csv, the figures and report.md, from the run files alone.

Per run and per condition (scenario x sea x controller x tracker): mean and sample standard
deviation over seeds (``ddof = 1``; 0 with a single seed, where report.md shows the value alone).
NaN (e.g. a range that never settles) is written as JSON ``null`` and an empty CSV cell.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usvdash.trials.metrics import METRIC_UNITS, MetricOptions, compute_metrics
from usvdash.trials.plots import plot_group
from usvdash.trials.runner import DEFAULT_CLEARANCE_M, load_run
from usvdash.trials.scenarios import TrialSpec

CHECKS = (
    ("in view >= 95 %", lambda m, d: m["in_view_pct"] >= 95.0),
    ("RMS range error <= 2 m after lock", lambda m, d: m["range_rms_m"] <= 2.0),
    ("never closer than half the stand-off", lambda m, d: m["min_distance_m"] >= 0.5 * d),
    ("no loss longer than 2 s", lambda m, d: m["max_loss_s"] <= 2.0),
    ("no collision", lambda m, d: not m.get("collisions", 0.0) > 0),
    (f"clearance to obstacles and vessels >= {DEFAULT_CLEARANCE_M:g} m (where there are any)",
     lambda m, d: not m.get("min_clearance_obstacles_m", math.inf) < DEFAULT_CLEARANCE_M),
    ("no COLREG rule violation", lambda m, d: not m.get("rule_violations", 0.0) > 0),
)


def _clean(x: float) -> float | None:
    return None if not math.isfinite(x) else x


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    groups: dict[tuple[str, ...], list[dict[str, float]]] = defaultdict(list)
    for row in rows:
        groups[(row["scenario"], row["sea"], row["controller"], row["tracker"])].append(row["metrics"])
    out = []
    for (scenario, sea, controller, tracker), ms in groups.items():
        mean, std = {}, {}
        for name in METRIC_UNITS:
            vals = np.array([m[name] for m in ms], dtype=float)
            vals = vals[np.isfinite(vals)]
            mean[name] = float(vals.mean()) if len(vals) else math.nan
            std[name] = float(vals.std(ddof=1)) if len(vals) > 1 else (0.0 if len(vals) else math.nan)
        out.append({"scenario": scenario, "sea": sea, "controller": controller, "tracker": tracker,
                    "n": len(ms), "mean": mean, "std": std})
    return out


def write_report(
    specs: Sequence[TrialSpec],
    out_dir: Path,
    *,
    standoff_m: float,
    failures: dict[str, str] | None = None,
    opts: MetricOptions | None = None,
    wall_s: float | None = None,
) -> dict[str, Any]:
    """Write everything under ``out_dir``; returns the metrics.json content."""
    failures = dict(failures or {})
    rows: list[dict[str, Any]] = []
    first_seed: dict[tuple[str, str, str, str], tuple[int, dict[str, np.ndarray]]] = {}
    for sp in specs:
        path = out_dir / "runs" / f"{sp.key}.npz"
        if not path.is_file():
            failures.setdefault(sp.key, "no result file")
            continue
        series = load_run(out_dir, sp)
        rows.append({"scenario": sp.scenario, "sea": sp.sea, "controller": sp.controller,
                     "tracker": sp.tracker, "seed": sp.seed, "duration_s": sp.duration_s,
                     "metrics": compute_metrics(series, opts)})
        first_seed.setdefault(sp.group, (sp.seed, series))
        if sp.seed < first_seed[sp.group][0]:
            first_seed[sp.group] = (sp.seed, series)
    summary = summarise(rows)

    figures: dict[str, list[str]] = {}
    conditions = sorted({(sp.scenario, sp.sea, sp.tracker) for sp in specs})
    for scenario, sea, tracker in conditions:
        runs = {c: first_seed[(scenario, sea, c, tracker)][1]
                for c in dict.fromkeys(sp.controller for sp in specs)
                if (scenario, sea, c, tracker) in first_seed}
        if runs:
            stem = f"{scenario}_{sea}_{tracker}"
            paths = plot_group(f"{scenario}, {sea} sea, tracker {tracker}", runs, out_dir, stem)
            figures[stem] = [p.name for p in paths]

    doc = {
        "units": METRIC_UNITS,
        "standoff_m": standoff_m,
        "runs": [{**r, "metrics": {k: _clean(v) for k, v in r["metrics"].items()}} for r in rows],
        "summary": [{**g, "mean": {k: _clean(v) for k, v in g["mean"].items()},
                     "std": {k: _clean(v) for k, v in g["std"].items()}} for g in summary],
        "failed": {k: v.strip().splitlines()[-1] if v.strip() else v for k, v in failures.items()},
        "figures": figures,
        "wall_s": wall_s,
    }
    (out_dir / "metrics.json").write_text(json.dumps(doc, indent=1))
    _write_csv(out_dir / "metrics.csv", rows, summary)
    (out_dir / "report.md").write_text(_markdown(doc, rows, summary, standoff_m, opts or MetricOptions()))
    return doc


def _write_csv(path: Path, rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> None:
    head = ["kind", "scenario", "sea", "controller", "tracker", "seed", *METRIC_UNITS]

    def fmt(x: float) -> str:
        return "" if not math.isfinite(x) else f"{x:.6g}"

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for r in rows:
            w.writerow(["run", r["scenario"], r["sea"], r["controller"], r["tracker"], r["seed"],
                        *(fmt(r["metrics"][k]) for k in METRIC_UNITS)])
        for g in summary:
            for kind in ("mean", "std"):
                w.writerow([kind, g["scenario"], g["sea"], g["controller"], g["tracker"], "",
                            *(fmt(g[kind][k]) for k in METRIC_UNITS)])


TABLE = ("heading_iae_rad_s", "pixel_iae_px_s", "range_rms_m", "settling_time_s", "overshoot_pct",
         "thrust_tv_n", "energy_n_s", "time_saturated_s", "in_view_pct", "max_loss_s", "min_distance_m",
         "supervisor_losses", "holds", "hold_time_s", "range_follow_time_s", "following_end",
         "min_clearance_m", "min_clearance_obstacles_m",
         "collisions", "rule_violations")


def _pm(g: dict[str, Any], k: str) -> str:
    """``mean ± std`` over seeds; the value alone for one run (a spread of one run is no figure)."""
    m, s = g["mean"][k], g["std"][k]
    if not math.isfinite(m):
        return "n/a"
    return f"{m:.3g}" if g["n"] < 2 or not math.isfinite(s) else f"{m:.3g} ± {s:.2g}"


def _markdown(doc: dict[str, Any], rows: list[dict[str, Any]], summary: list[dict[str, Any]],
              standoff_m: float, opts: MetricOptions) -> str:
    lines = ["# Closed-loop trials", "",
             f"{len(rows)} runs; stand-off {standoff_m:g} m; range RMS after t >= {opts.lock_s:g} s. "
             "Errors are measured on the simulator's truth; mean ± sample std over seeds (the value"
             " alone where n = 1). "
             "Definitions: usvdash/trials/metrics.py and docs/control.md.", ""]
    if doc.get("wall_s") is not None:
        lines += [f"Wall time of this trial: {doc['wall_s']:.1f} s.", ""]
    losses = sum(int(r["metrics"].get("supervisor_losses", 0)) for r in rows)
    holds = sum(int(r["metrics"].get("holds", 0)) for r in rows)
    ranged = sum(float(r["metrics"].get("range_follow_time_s", 0.0)) > 0 for r in rows)
    following = sum(float(r["metrics"].get("following_end", 0.0)) == 1.0 for r in rows)
    lines += ["## Supervisor", "",
              f"Every run goes through the live loop's supervisor: {losses} track losses and {holds}"
              " holds (zero thrust on a lost track after `safety.coast_s`, or after"
              f" `safety.range_follow_s` on the LiDAR's track of the target: {ranged} runs used it)"
              f" over all runs; {following}/{len(rows)} runs end following the target on the camera.", ""]
    lines += ["## Checks per run", ""]
    for label, ok in CHECKS:
        passed = sum(bool(ok(r["metrics"], standoff_m)) for r in rows)
        bad = [f"{r['scenario']}/{r['sea']}/{r['controller']}/s{r['seed']}" for r in rows
               if not ok(r["metrics"], standoff_m)]
        lines.append(f"- {label}: {passed}/{len(rows)}" + (f" (fails: {', '.join(bad[:8])})" if bad else ""))
    if doc["failed"]:
        lines += ["", f"**{len(doc['failed'])} runs failed** (tracebacks in runs/*.error.txt):"]
        lines += [f"- {k}: {v}" for k, v in doc["failed"].items()]
    by_cond: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for g in summary:
        by_cond[(g["scenario"], g["sea"], g["tracker"])].append(g)
    for (scenario, sea, tracker), groups in sorted(by_cond.items()):
        stem = f"{scenario}_{sea}_{tracker}"
        lines += ["", f"## {scenario}, {sea} sea, tracker {tracker}", "",
                  "| controller | n | " + " | ".join(f"{k} ({METRIC_UNITS[k]})" for k in TABLE) + " |",
                  "|---|---|" + "---|" * len(TABLE)]
        for g in groups:
            lines.append(f"| {g['controller']} | {g['n']} | " + " | ".join(_pm(g, k) for k in TABLE) + " |")
        for name in doc["figures"].get(stem, []):
            lines += ["", f"![{name}]({name})"]
    lines += ["", "All metrics of every run: metrics.csv and metrics.json.", ""]
    return "\n".join(lines)
