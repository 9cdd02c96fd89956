"""``usvdash export FILE --out DIR``: a recording's picks as OTB benchmark sequences."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="an MCAP recording")
    parser.add_argument("--out", required=True, help="folder for the sequences (OTB layout)")
    parser.add_argument("--name", help="sequence name (default: the file's name)")


def run(args: argparse.Namespace) -> int:
    from usvdash.recording.export import export_otb

    for seq in export_otb(Path(args.file), Path(args.out), name=args.name):
        print(f"export: {seq.path} ({seq.frames} frames; labels: {seq.labels})")
    return 0
