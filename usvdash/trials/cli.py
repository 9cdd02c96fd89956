"""``usvdash trial``: closed-loop controller x tracker trials in the simulator.

    usvdash trial --scenario line,triangle --sea calm,storm --controller pid,smc,lqr \
        --tracker oracle --seeds 3 --out out/trial [--duration-s 120] [--workers 2]
        [--scheduler tcp://HOST:PORT | --scheduler local] [--vehicles family:N:SEED]

Writes ``runs/*.npz`` (one per run; existing ones are reused), ``metrics.json``, ``metrics.csv``,
the figures (PNG) and ``report.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from usvdash.errors import ConfigError, check_choice
from usvdash.presets import scenario_help, scenario_names, sea_presets

TRIAL_SCENARIO_HELP = "target paths, comma-separated: " + scenario_help(without=("waypoints",))
"""``usvdash.trials.scenarios.SCENARIOS`` (all but ``waypoints``, which needs points), from
usvdash.presets so that --help loads no settings; tests/unit/test_cli_vocabulary.py checks it."""


def _names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="line,triangle",
                        help=TRIAL_SCENARIO_HELP)
    parser.add_argument("--sea", default="calm,storm",
                        help=f"sea/weather presets, comma-separated: {', '.join(sea_presets())}")
    parser.add_argument("--controller", default="pid,smc,lqr", help="controllers, comma-separated")
    parser.add_argument("--tracker", default="oracle",
                        help="trackers, comma-separated (oracle = ground truth, no rendering)")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 per condition")
    parser.add_argument("--duration-s", type=float, default=120.0, help="simulated time per run")
    parser.add_argument("--out", default="out/trial", help="output folder")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                        help="parallel processes (1 = in this process)")
    parser.add_argument("--lock-s", type=float, default=20.0,
                        help="range RMS is taken after this time (s)")
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT|local",
                        help="run on Dask: an existing scheduler, or 'local' for a LocalCluster of"
                             " --workers processes (results are the same as in one process)")
    parser.add_argument("--vehicles", default=None, metavar="family:N:SEED",
                        help="run every condition on N sampled boats of a family (scaled mass,"
                             " inertia, drag, thrust, asymmetry, sway-yaw coupling, current)")
    parser.add_argument("--speed-law", choices=["standoff", "paper"], default=None,
                        help="override pipeline.guidance.speed_law")
    parser.add_argument("--record", action="store_true",
                        help="record the camera frames too (every run is recorded as MCAP in OUT/recordings/:"
                             " boxes, navigation, setpoints, thrust, events; frames make a run several times"
                             " slower, since a trial keeps every one; docs/recording.md)")
    parser.add_argument("--no-record", action="store_true", help="record nothing")


def check_arguments(args: argparse.Namespace) -> None:
    """Numbers and names checked before the settings and the runner load, so a bad option is refused
    at once (``build_specs`` checks the names against the registries again)."""
    from usvdash.plugin_settings import registry_at

    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    if not args.duration_s > 0:
        raise ConfigError(f"--duration-s must be > 0, got {args.duration_s}")
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if not args.lock_s >= 0:
        raise ConfigError(f"--lock-s must be >= 0, got {args.lock_s}")
    for kind, text, choices in (("scenario", args.scenario, scenario_names(without=("waypoints",))),
                                ("sea", args.sea, sea_presets())):
        for name in _names(text):
            check_choice(kind, name, choices)
    for text, address in ((args.controller, "usvdash.control.registry:CONTROLLERS"),
                          (args.tracker, "usvdash.pipeline.trackers.registry:TRACKERS")):
        for name in _names(text):  # the registry's own message names the kind and lists the choices
            registry_at(address).spec(name)


def run(args: argparse.Namespace) -> int:
    check_arguments(args)
    from tqdm import tqdm

    from usvdash.config import load_settings, with_override
    from usvdash.trials.metrics import MetricOptions
    from usvdash.trials.report import write_report
    from usvdash.trials.runner import run_all
    from usvdash.trials.scenarios import build_specs

    settings = load_settings(getattr(args, "config", None))
    if args.speed_law:
        settings = with_override(settings, "pipeline.guidance.speed_law", args.speed_law)
    # every run is recorded; its frames only when asked (a trial keeps every frame, which is slow)
    if getattr(args, "no_record", False):
        settings = with_override(settings, "recording.enabled", False)
    settings = with_override(settings, "recording.images", bool(getattr(args, "record", False)))
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if not args.lock_s >= 0:
        raise ConfigError(f"--lock-s must be >= 0, got {args.lock_s}")
    specs = build_specs(
        scenarios=_names(args.scenario), seas=_names(args.sea), controllers=_names(args.controller),
        trackers=_names(args.tracker), seeds=args.seeds, duration_s=args.duration_s,
        vehicles=args.vehicles,
    )
    from usvdash.control import make_controller

    for name in dict.fromkeys(sp.controller for sp in specs):  # bad gains: fail before any run
        make_controller(name, vehicle=settings.vehicle, thrusters=settings.vehicle.thrusters,
                        **settings.control.gains.get(name, {}))
    out = Path(args.out)
    t0 = time.perf_counter()
    with tqdm(total=len(specs), desc="trial", unit="run") as bar:
        def done(spec, err):  # type: ignore[no-untyped-def]
            bar.set_postfix_str(f"{spec.key}{' FAILED' if err else ''}", refresh=False)
            bar.update(1)

        failures = run_all(specs, settings, out, workers=args.workers, on_done=done,
                           scheduler=args.scheduler)
    wall_s = time.perf_counter() - t0
    doc = write_report(specs, out, standoff_m=settings.pipeline.guidance.standoff_m,
                       failures=failures, opts=MetricOptions(lock_s=args.lock_s), wall_s=wall_s)
    print(f"{len(doc['runs'])} runs in {wall_s:.1f} s -> {out / 'report.md'}")
    if failures:
        print(f"{len(failures)} runs failed; see {out / 'runs'}/*.error.txt")
        return 1
    return 0
