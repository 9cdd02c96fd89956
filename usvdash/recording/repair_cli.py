"""``usvdash repair IN.mcap OUT.mcap``: a copy of a recording cut short, with summary and footer."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a usvdash MCAP recording, e.g. one whose writer was killed")
    parser.add_argument("out", help="the repaired copy to write (the input is not changed)")


def run(args: argparse.Namespace) -> int:
    from usvdash.recording.repair import repair

    result = repair(Path(args.file), Path(args.out))
    state = "ended cleanly" if result.complete else f"was cut short ({result.torn})"
    print(f"repair: {args.file} {state}; wrote {result.messages} messages on {result.channels} channels, "
          f"{result.metadata} metadata records, with summary and footer, to {args.out}")
    return 0
