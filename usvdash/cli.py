"""The one entry point: ``usvdash <command>``.

Each command lives beside the code it drives and exposes two functions:
``add_arguments(parser)`` and ``run(args) -> int``. The table below maps command names to
those modules; a module is imported only when its command runs, so ``usvdash --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from usvdash.errors import ConfigError

COMMANDS: dict[str, tuple[str, str]] = {
    "serve": ("usvdash.api.cli", "run the operator dashboard (web server + live loop)"),
    "sim": ("usvdash.sim.cli", "render a simulator scenario to MP4 + ground truth + telemetry"),
    "dataset": ("usvdash.sim.dataset_cli", "write a synthetic maritime tracking data set"),
    "bench": ("usvdash.bench.cli", "benchmark trackers on data sets (AUC, OP50, OP75, ...)"),
    "trial": ("usvdash.trials.cli", "closed-loop controller/tracker trials in the simulator"),
    "identify": ("usvdash.identify.cli", "identify the boat's model (zig-zag + speed step) and derive gains"),
    "models": ("usvdash.pipeline.trackers.models_cli", "list, fetch and verify tracker model files"),
    "sheet": ("usvdash.sim.sheet_cli", "render a contact sheet of the simulator's conditions"),
    "replay": ("usvdash.api.replay_cli", "play an MCAP recording in the dashboard (timeline, pause, seek)"),
    "train": ("usvdash.learn.train_cli", "train a tracker (siamfc, ...) on synthetic and real sequences"),
    "export": ("usvdash.recording.export_cli", "write a recording's frames and boxes as an OTB sequence"),
    "fake-autopilot": ("usvdash.fakeap.cli",
                       "a fake ArduPilot boat on loopback: MAVLink + MJPEG camera (tests, demos)"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usvdash", description="Vision-guided target tracking for unmanned surface vehicles."
    )
    parser.add_argument("--config", help="YAML settings file (default: $USVDASH_CONFIG)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        cmd = sub.add_parser(name, help=help_text, description=help_text)
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:  # one broken command must not take the others down
            cmd.set_defaults(_unbuilt=f"{name}: unavailable ({exc})")
            continue
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if getattr(args, "_unbuilt", None):
        print(f"usvdash {args._unbuilt}", file=sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except ConfigError as exc:
        print(f"usvdash {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
