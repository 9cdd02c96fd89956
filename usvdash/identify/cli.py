"""``usvdash identify``: fit the boat's model from a zig-zag 10/10 and a speed step.

    usvdash identify --out out/ident                          # the simulated boat (sim.vehicle)
    usvdash identify --vehicles family:200:0 --boat 3 --out out/ident
    usvdash identify --log-step step.csv --log-zigzag zz.csv --out out/ident   # a boat's logs

In the simulator the manoeuvres run through the world backend (open loop on the thrusters,
bounded: at most full forward thrust, +-10 deg zig-zag, 60 s + 75 s). A log is a CSV with
``t_s, psi_rad, r_rad_s, u_m_s, thrust_left_n, thrust_right_n`` (+ ``u_water_m_s`` and
``sway_water_m_s``, a DVL's water track: with the sway the sway-yaw model is fitted on it too,
``usvdash.identify.swaymeasured``), one row per control period. Prints each parameter with its
95% interval (and, in the simulator, the true value and the error), and writes
``identified.yaml`` (the identified ``vehicle`` and the gains derived from it, loadable with
``--config``), ``fit.json`` and ``fit.png``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from usvdash.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="out/identify", help="output folder")
    parser.add_argument("--vehicles", default=None, metavar="family:N:SEED",
                        help="identify a boat of this family (simulator), with --boat")
    parser.add_argument("--boat", type=int, default=0, help="index of the family's boat")
    parser.add_argument("--log-step", default=None, help="telemetry CSV of a speed step")
    parser.add_argument("--log-zigzag", default=None, help="telemetry CSV of a zig-zag 10/10")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (sensor noise)")


def run(args: argparse.Namespace) -> int:
    if bool(args.log_step) != bool(args.log_zigzag):  # before anything loads: a fast, clear refusal
        raise ConfigError("give both --log-step and --log-zigzag (or neither: the simulator)")
    import yaml  # here, not at the top: --help and bad options load neither the settings nor the fits

    from usvdash.config import load_settings
    from usvdash.control.registry import controller_class
    from usvdash.identify.model import identified_vehicle, true_parameters
    from usvdash.identify.run import identify_in_sim, identify_series, read_log, rigid_fraction_of

    settings = load_settings(getattr(args, "config", None))
    truth = None
    if args.log_step or args.log_zigzag:
        if not (args.log_step and args.log_zigzag):
            raise ConfigError("give both --log-step and --log-zigzag (or neither: the simulator)")
        try:
            fit = identify_series(read_log(Path(args.log_step)), read_log(Path(args.log_zigzag)),
                                  settings.vehicle.thrusters.lag_s,
                                  rigid_fraction=rigid_fraction_of(settings.vehicle))
        except (OSError, ValueError) as exc:
            raise ConfigError(str(exc)) from None
        raw = None
    else:
        if args.vehicles:
            from usvdash.trials.family import parse_vehicles, sample_boat
            from usvdash.trials.manoeuvre import calm_settings

            n, family_seed = parse_vehicles(args.vehicles)
            if not 0 <= args.boat < n:
                raise ConfigError(f"--boat must be in 0..{n - 1}, got {args.boat}")
            boat = sample_boat(args.boat, family_seed)
            settings = calm_settings(boat.vehicle, settings.vehicle, boat.current_m_s, seed=args.seed)
        fit, raw = identify_in_sim(settings, seed=args.seed)
        truth = true_parameters(settings.simulated_vehicle, fit.speed_m_s)
    vehicle = identified_vehicle(fit, settings.vehicle)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = _rows(fit, truth)
    print(_legend(rows, simulated=truth is not None))
    for row in rows:
        print(_line(*row))
    gains = {}
    for name in ("pid", "smc", "lqr"):
        cls: Any = controller_class(name)
        gains[name] = {k: float(v) for k, v in cls.derive(vehicle, vehicle.thrusters).items()}
    doc = {"vehicle": json.loads(vehicle.model_dump_json()), "control": {"gains": gains}}
    (out / "identified.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    (out / "fit.json").write_text(json.dumps({
        "parameters": [dict(zip(("name", "value", "ci95", "true", "error_pct"), r, strict=True))
                       for r in rows],
        "zigzag_speed_m_s": fit.speed_m_s,
        "gyro_bias_rad_s": fit.rate_bias_rad_s,
        "rms": {"surge_m_s": fit.surge.rms_m_s, "yaw_rad_s": fit.yaw.rms_rad_s,
                **({"sway_m_s": fit.sway_yaw.sway.rms_m_s}
                   if fit.sway_yaw is not None and fit.sway_yaw.sway is not None else {})}}, indent=1))
    written = [f"{out / 'identified.yaml'} (use with --config)", str(out / "fit.json")]
    if raw is not None:
        _plot(raw, fit, settings.vehicle.thrusters.lag_s, out / "fit.png")
        written.append(f"{out / 'fit.png'} (measured vs model)")
    print(f"-> {', '.join(written)}")
    return 0


def _legend(rows: list[tuple[str, float, float, Any, Any]], *, simulated: bool) -> str:
    """What the columns and the suffixes mean, printed once above the rows."""
    text = "parameter = estimate +- its 95% interval"
    if simulated:
        text += "; the simulated boat's true value and the estimate's error beside it"
    if any(name.endswith("@1") for name, *_ in rows):
        text += ("\n  @1: the first-order (Nomoto) yaw fit, biased on a boat with sway-yaw coupling;"
                 " the unsuffixed k_rad_s_n, t_s, n_s_rad follow from the sway-yaw fit")
    return text


def _line(name: str, value: float, ci: float, true: Any, err: Any) -> str:
    """One parameter's row; a value derived from others has no interval and says so (no ``nan``)."""
    text = f"{name:>22} = {value:.5g} " + (f"+- {ci:.2g} (95%)" if math.isfinite(ci)
                                             else "(derived from the fitted ones; no interval)")
    if true is not None:
        text += f"   true {true:.5g}" + ("" if err is None else f"   error {err:+.1f}%")
    if math.isfinite(ci) and abs(value) <= ci and true != 0:
        text += "   (interval includes 0: these manoeuvres hardly excite it, so its error says little)"
    return text


def _rows(fit: Any, truth: dict[str, float] | None) -> list[tuple[str, float, float, Any, Any]]:
    s, y = fit.surge, fit.yaw
    items = [("m_kg", s.m_kg), ("d1_n_s_m", s.d1_n_s_m), ("d2_n_s2_m2", s.d2_n_s2_m2),
             ("k_rad_s_n", y.k_rad_s_n), ("t_s", y.t_s), ("n_s_rad", y.n_s_rad),
             ("asymmetry", y.asymmetry)]
    rows = []
    for name, est in items:
        true = truth.get(name) if truth else None
        err = None if true is None or true == 0 else (est.value - true) / abs(true) * 100.0
        rows.append((name, est.value, est.ci95, true, err))
    sy = fit.sway_yaw
    if sy is not None:
        rows = [(f"{n}@1", v, c, t, e) for n, v, c, t, e in rows if n in ("k_rad_s_n", "t_s", "n_s_rad")] + [
            r for r in rows if r[0] not in ("k_rad_s_n", "t_s", "n_s_rad", "asymmetry")]
        for name, est in (("b_rad_s2_n", sy.b_rad_s2_n), ("a11_1_s", sy.a11_1_s),
                          ("a22_1_s", sy.a22_1_s), ("g_1_s2", sy.g_1_s2),
                          ("beta_1_rad", sy.beta_1_rad), ("asymmetry", sy.asymmetry)):
            rows.append(_row(name, est.value, est.ci95, truth))
        if sy.sway is not None:
            for name, est in (("kv_1_m", sy.sway.kv_1_m), ("mass_ratio", sy.sway.mass_ratio),
                              ("c_over_i_1_m2", sy.sway.c_over_i_1_m2), ("delay_s", sy.sway.delay_s)):
                rows.append(_row(name, est.value, est.ci95, truth))
        for name, value in (("k_rad_s_n", sy.k_rad_s_n), ("t_s", sy.t_s), ("n_s_rad", sy.n_s_rad)):
            rows.append(_row(name, value, math.nan, truth))
        y = sy.as_first_order()
    if truth:
        kt = y.k_rad_s_n.value / y.t_s.value
        rows.append(("k_over_t_rad_s2_n", kt, math.nan, truth["k_over_t_rad_s2_n"],
                     (kt - truth["k_over_t_rad_s2_n"]) / abs(truth["k_over_t_rad_s2_n"]) * 100))
    return rows


def _row(name: str, value: float, ci: float, truth: dict[str, float] | None
         ) -> tuple[str, float, float, Any, Any]:
    true = truth.get(name) if truth else None
    if name == "asymmetry" or true is None or true == 0:
        return (name, value, ci, true, None)
    return (name, value, ci, true, (value - true) / abs(true) * 100.0)


def _plot(raw: dict[str, Any], fit: Any, lag_s: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from usvdash.identify.fit import _simulate_surge, _simulate_yaw, lagged

    st, zz = raw["speed_step"], raw["zigzag"]
    fig, ax = plt.subplots(2, 1, figsize=(9, 6))
    t1 = lagged(st["t"], st["left"], lag_s) + lagged(st["t"], st["right"], lag_s)
    u_meas = st["u_water"] if np.all(np.isfinite(st["u_water"])) else st["u"]
    s = fit.surge
    ax[0].plot(st["t"], u_meas, lw=0.8, label="measured")
    ax[0].plot(st["t"], _simulate_surge(np.array([s.m_kg.value, s.d1_n_s_m.value, s.d2_n_s2_m2.value]),
                                        st["t"], t1, float(u_meas[0])), label="model")
    ax[0].set(xlabel="t (s)", ylabel="u (m/s)", title="speed step")
    m = zz["t"] >= 15.0
    left, right = lagged(zz["t"], zz["left"], lag_s)[m], lagged(zz["t"], zz["right"], lag_s)[m]
    y = fit.yaw
    alpha = 1.0 / y.t_s.value
    p = np.array([y.k_rad_s_n.value * alpha, alpha, y.n_s_rad.value * alpha, y.asymmetry.value])
    ax[1].plot(zz["t"][m], zz["r"][m], lw=0.8, label="measured")
    ax[1].plot(zz["t"][m], _simulate_yaw(p, zz["t"][m], left + right, right - left,
                                         float(zz["r"][m][0])), label="model")
    ax[1].set(xlabel="t (s)", ylabel="r (rad/s)", title="zig-zag 10/10")
    for a in ax:
        a.legend()
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
