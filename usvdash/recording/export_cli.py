"""``usvdash export FILE --out DIR``: a recording's picks as OTB benchmark sequences.

Progress (reading the file, then a bar over the frames written) goes to stderr; the sequences
written are listed on stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from usvdash.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="an MCAP recording")
    parser.add_argument("--out", required=True, help="folder for the sequences (OTB layout)")
    parser.add_argument("--name", help="sequence name (default: the file's name)")


def run(args: argparse.Namespace) -> int:
    if not Path(args.file).is_file():  # before the reader (MCAP, numpy) loads: refused at once
        raise ConfigError(f"recording '{args.file}' not found")
    from tqdm import tqdm

    from usvdash.recording.export import export_otb
    from usvdash.recording.reader import open_recording

    print(f"export: reading {args.file}", file=sys.stderr, flush=True)
    recording = open_recording(Path(args.file))
    with tqdm(desc="export", unit="frame", file=sys.stderr) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        sequences = export_otb(recording, Path(args.out), name=args.name, progress=progress)
    for seq in sequences:
        print(f"export: {seq.path} ({seq.frames} frames; labels: {seq.labels})")
    return 0
