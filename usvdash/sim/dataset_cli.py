"""``usvdash dataset synth``: write the synthetic GOT-10k-layout data set (usvdash.sim.dataset)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tqdm import tqdm

from usvdash.config import load_settings
from usvdash.errors import ConfigError
from usvdash.sim.dataset import CONDITIONS, synth
from usvdash.sim.options import check_resolution, world_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND", required=True)
    p = sub.add_parser("synth", help="render sequences over: " + ", ".join(CONDITIONS),
                       description="Synthetic maritime tracking sequences in the GOT-10k layout.")
    p.add_argument("--out", required=True, help="output folder (list.txt + one folder per sequence)")
    p.add_argument("--sequences", type=int, default=len(CONDITIONS), help="number of sequences (default 8)")
    p.add_argument("--frames", type=int, default=150, help="frames per sequence (default 150)")
    p.add_argument("--seed", type=int, default=0, help="data-set seed: same seed, same bytes")
    p.add_argument("--width", type=int, help="image width (default: sim.camera.width_px)")
    p.add_argument("--height", type=int, help="image height (default: sim.camera.height_px)")
    p.add_argument("--sea", choices=["calm", "moderate", "rough"], help="sea state of every sequence "
                   "(default: each condition's own)")
    p.add_argument("--visibility", choices=["clear", "haze", "fog", "dust"],
                   help="visibility of every sequence (default: each condition's own)")
    p.add_argument("--distractors", type=int, help="distractor boats in every sequence, 0..10 "
                   "(default: each condition's own)")


def run(args: argparse.Namespace) -> int:
    if args.dataset_command != "synth":  # argparse enforces it; kept for direct calls
        raise ConfigError(f"dataset sub-command '{args.dataset_command}' unknown; choose one of: synth")
    if not 1 <= args.sequences <= 10000:
        raise ConfigError(f"--sequences must be in 1..10000, got {args.sequences}")
    if not 1 <= args.frames <= 100000:
        raise ConfigError(f"--frames must be in 1..100000, got {args.frames}")
    check_resolution(args.width, args.height)
    base = world_settings(load_settings(args.config).sim,
                          argparse.Namespace(width=args.width, height=args.height))
    patch: dict[str, Any] = {}
    if getattr(args, "sea", None):
        patch["sea"] = {"state": args.sea, "gain": None, "period_s": None}
    if getattr(args, "visibility", None):
        patch["visibility"] = {"kind": args.visibility, "visibility_m": None}
    if getattr(args, "distractors", None) is not None:
        if not 0 <= args.distractors <= 10:
            raise ConfigError(f"--distractors must be in 0..10, got {args.distractors}")
        patch["target"] = {"distractors": args.distractors}
    with tqdm(total=args.sequences, desc="dataset synth", unit="seq") as bar:
        names = synth(Path(args.out), base, args.sequences, args.frames, args.seed, lambda i: bar.update(1),
                      patch=patch or None)
    print(f"wrote {len(names)} sequences x {args.frames} frames to {args.out}")
    return 0
