"""The one entry point: ``usvdash <command>``.

Each command lives beside the code it drives and exposes two functions:
``add_arguments(parser)`` and ``run(args) -> int``. The table below maps command names to
those modules. Only the module of the command being run is imported (its options are added to
its sub-parser alone), and those modules import their heavy code inside ``run``, so any
``--help`` and any argument error answer without loading the app, the loop or OpenCV
(``tests/unit/test_cli_startup.py`` checks which modules a ``--help`` loads).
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
    "export-ros2": ("usvdash.recording.ros2_cli", "write a recording as a ROS 2 bag (rosbag2 folder, MCAP, CDR)"),
    "repair": ("usvdash.recording.repair_cli", "copy a recording cut short (killed) with its summary and footer"),
    "fake-autopilot": ("usvdash.fakeap.cli",
                       "a fake ArduPilot boat on loopback: MAVLink + MJPEG camera (tests, demos)"),
}


def chosen_command(argv: Sequence[str]) -> str | None:
    """The command named in ``argv`` (the first word that is not an option or ``--config``'s value)."""
    skip = False
    for word in argv:
        if skip:
            skip = False
        elif word == "--config":
            skip = True
        elif word == "--":
            continue
        elif not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; only the command named in ``argv`` gets its options (and its module imported).

    Without ``argv`` every command's module is imported, as a caller that lists all options needs.
    """
    parser = argparse.ArgumentParser(
        prog="usvdash", description="Vision-guided target tracking for unmanned surface vehicles."
    )
    parser.add_argument("--config", help="YAML settings file (default: $USVDASH_CONFIG)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = None if argv is None else chosen_command(argv)
    for name, (module_name, help_text) in COMMANDS.items():
        cmd = sub.add_parser(name, help=help_text, description=help_text)
        if argv is not None and name != wanted:
            continue
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:  # one broken command must not take the others down
            cmd.set_defaults(_unbuilt=f"{name}: unavailable ({exc})")
            continue
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(words)
    args = parser.parse_args(words)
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
