"""``usvdash export-ros2 IN.mcap OUT``: a recording as a ROS 2 bag (rosbag2 folder, MCAP, CDR).

Needs the ``ros2`` extra (``pip install 'usvdash[ros2]'``); prints the topics written on stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from usvdash.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a usvdash MCAP recording")
    parser.add_argument("out", help="the bag folder to write (new, or empty)")


def run(args: argparse.Namespace) -> int:
    if not Path(args.file).is_file():  # before the libraries load: refused at once
        raise ConfigError(f"recording '{args.file}' not found")
    try:
        import mcap_ros2  # noqa: F401
        import rosbags  # noqa: F401
    except ModuleNotFoundError as exc:
        raise ConfigError(f"export-ros2 needs the ros2 extra ({exc.name} is missing): "
                          "pip install 'usvdash[ros2]'") from None
    from usvdash.recording.ros2 import export_ros2

    print(f"export-ros2: reading {args.file}", file=sys.stderr, flush=True)
    result = export_ros2(Path(args.file), Path(args.out))
    for topic, n in result.counts.items():
        print(f"export-ros2: {topic} {n}")
    if not result.complete:
        print("export-ros2: the recording was cut short; exported up to its last whole chunk", file=sys.stderr)
    print(f"export-ros2: wrote {result.folder} (ros2 bag play {result.folder})")
    return 0
