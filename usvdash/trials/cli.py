"""``usvdash trial``: closed-loop controller x tracker trials in the simulator.

    usvdash trial --scenario line,triangle --sea calm,storm --controller pid,smc,lqr \
        --tracker oracle --seeds 3 --out out/trial [--duration-s 120] [--workers 2]
        [--scheduler tcp://HOST:PORT | --scheduler local] [--vehicles family:N:SEED]
        [--world sitl [--mavlink tcp:127.0.0.1:5760] [--sitl-dir DIR] [--sitl-speedup N]]

Writes ``runs/*.npz`` (one per run; existing ones are reused), ``metrics.json``, ``metrics.csv``,
the figures (PNG) and ``report.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

from usvdash.errors import ConfigError, check_choice
from usvdash.presets import scenario_help, scenario_names, sea_presets
from usvdash.sitl.launch import DEFAULT_HULL, HULLS

if TYPE_CHECKING:
    from usvdash.config import Settings
    from usvdash.trials.scenarios import TrialSpec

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
    parser.add_argument("--world", choices=["sim", "sitl"], default="sim",
                        help="sim: the embedded simulator moves the boat; sitl: ArduPilot SITL does (its"
                             " speed and steering loops, its physics), the simulator keeps the scene and"
                             " the camera (runs one by one at SITL's pace; docs/hardware.md)")
    parser.add_argument("--mavlink", default="tcp:127.0.0.1:5760",
                        help="--world sitl: the autopilot's MAVLink connection")
    parser.add_argument("--sitl-dir", default=None, metavar="DIR",
                        help="--world sitl: start SITL from this folder (ardurover, params/, rover.sh; root)"
                             " and join its network namespace; without it, SITL must already listen")
    parser.add_argument("--sitl-speedup", type=float, default=1.0,
                        help="--world sitl: SITL's --speedup (given to rover.sh with --sitl-dir, else the one"
                             " it was started with); below 1 where the loop cannot keep up in real time")
    parser.add_argument("--sitl-model", choices=sorted(HULLS), default=DEFAULT_HULL,
                        help="--world sitl: SITL's hull (rover.sh --model): one rudder (Rover reverses the"
                             " steering astern, so the boat can back off) or twin thrusters (skid steer; SITL's"
                             " hull turns the wrong way astern for Rover's mixer, so turns stay ahead); without"
                             " --sitl-dir, the one SITL was started with (docs/hardware.md, \"Two hulls\")")
    parser.add_argument("--sitl-params", default=None, metavar="FILE",
                        help="--world sitl with --sitl-dir: extra SITL parameters (.parm) loaded last;"
                             " default: the hull's own in usvdash/sitl/ (no weather; cruise point, turn-rate loop)")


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
    if not args.sitl_speedup > 0:
        raise ConfigError(f"--sitl-speedup must be > 0, got {args.sitl_speedup}")
    if getattr(args, "world", "sim") == "sitl" and args.scheduler:
        raise ConfigError("--world sitl runs on one autopilot, one run at a time: drop --scheduler")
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
    if getattr(args, "world", "sim") == "sitl":
        return _run_sitl(args, specs, settings, out)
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


def _run_sitl(args: argparse.Namespace, specs: list[TrialSpec], settings: Settings, out: Path) -> int:
    """``--world sitl``: the runs on ArduPilot SITL (started here with ``--sitl-dir``), then the report."""
    import contextlib
    import signal
    import sys
    import tempfile

    from usvdash.sitl.trial import autopilot_gains, run_sitl_trials
    from usvdash.trials.metrics import MetricOptions
    from usvdash.trials.report import write_report

    settings, profiled = autopilot_gains(settings)
    if profiled:
        print("pid: the autopilot profile (surge feed-forward, turn rate from the heading error;"
              " control.gains.pid overrides it)")
    record_dir = out / "recordings" if settings.recording.enabled else None
    t0 = time.perf_counter()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # SITL is stopped on the way out
    with contextlib.ExitStack() as stack:
        speedup = args.sitl_speedup
        hull = HULLS[args.sitl_model]
        if args.sitl_dir:
            from usvdash.sitl.launch import SitlProcess

            state = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="usvdash-sitl-")))
            params = Path(args.sitl_params).resolve() if args.sitl_params else hull.params
            if not params.is_file():
                raise ConfigError(f"--sitl-params: no such file {params}")
            stack.enter_context(SitlProcess(Path(args.sitl_dir), state, speedup=speedup, params=params,
                                            model=hull.model))
            print(f"SITL {hull.model} started (speedup {speedup:g}); waiting for it to arm in GUIDED")
        failures, timings = run_sitl_trials(specs, settings, out, connection=args.mavlink,
                                            speedup=speedup, astern_turns=hull.astern_turns,
                                            record_dir=record_dir)
    wall_s = time.perf_counter() - t0
    doc = write_report(specs, out, standoff_m=settings.pipeline.guidance.standoff_m,
                       failures=failures, opts=MetricOptions(lock_s=args.lock_s), wall_s=wall_s)
    for key, t in timings.items():
        print(f"{key}: {t['late_periods']:.0f} of {t['periods']:.0f} periods late (> 1.5 x),"
              f" {t['stalls']:.0f} stalls, longest {t['max_period_s'] * 1e3:.0f} ms, {t['wall_s']:.0f} s wall")
    print(f"{len(doc['runs'])} runs on SITL in {wall_s:.1f} s -> {out / 'report.md'}")
    if failures:
        print(f"{len(failures)} runs failed; see {out / 'runs'}/*.error.txt")
        return 1
    return 0
