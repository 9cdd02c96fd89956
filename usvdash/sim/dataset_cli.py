"""``usvdash dataset synth``: write the synthetic GOT-10k-layout data set (usvdash.sim.dataset)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from usvdash.errors import ConfigError, check_choice
from usvdash.presets import PRESETS, VISIBILITY_NAMES, merge_patch, sea_presets
from usvdash.sim.options import check_resolution, world_settings

CONDITION_NAMES = ("calm", "moderate", "storm_dust", "fog", "glare", "distractors", "fast_manoeuvre",
                   "scale_change")
"""``usvdash.sim.dataset.CONDITIONS``'s names, written out for ``--help`` (that module loads OpenCV and
the world); tests/unit/test_cli_vocabulary.py checks they agree."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND", required=True)
    p = sub.add_parser("synth", help="render sequences over: " + ", ".join(CONDITION_NAMES),
                       description="Synthetic maritime tracking sequences in the GOT-10k layout.")
    p.add_argument("--out", required=True, help="output folder (list.txt + one folder per sequence)")
    p.add_argument("--sequences", type=int, default=len(CONDITION_NAMES),
                   help=f"number of sequences (default {len(CONDITION_NAMES)}, one per condition)")
    p.add_argument("--frames", type=int, default=150, help="frames per sequence (default 150)")
    p.add_argument("--seed", type=int, default=0, help="data-set seed: same seed, same bytes")
    p.add_argument("--width", type=int, help="image width (default: sim.camera.width_px)")
    p.add_argument("--height", type=int, help="image height (default: sim.camera.height_px)")
    p.add_argument("--sea", choices=sea_presets(), metavar="PRESET",
                   help=f"sea preset of every sequence (waves, wind, visibility, lens; the same as in sim, serve"
                        f" and trial): {', '.join(sea_presets())} (default: each condition's own)")
    p.add_argument("--visibility", choices=VISIBILITY_NAMES, metavar="KIND",
                   help=f"visibility of every sequence, over --sea's: {', '.join(VISIBILITY_NAMES)}"
                        " (default: each condition's own)")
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
    from tqdm import tqdm  # here, not at the top: --help and bad options load no simulator

    from usvdash.config import load_settings
    from usvdash.sim.dataset import synth

    base = world_settings(load_settings(args.config).sim,
                          argparse.Namespace(width=args.width, height=args.height))
    patch: dict[str, Any] = {}
    if getattr(args, "sea", None):  # the whole preset, as sim applies it: waves, wind, visibility, lens
        patch = merge_patch(patch, PRESETS[check_choice("sea", args.sea, PRESETS)])
    if getattr(args, "visibility", None):
        patch = merge_patch(patch, {"visibility": {"kind": args.visibility, "visibility_m": None}})
    if getattr(args, "distractors", None) is not None:
        if not 0 <= args.distractors <= 10:
            raise ConfigError(f"--distractors must be in 0..10, got {args.distractors}")
        patch["target"] = {"distractors": args.distractors}
    with tqdm(total=args.sequences, desc="dataset synth", unit="seq") as bar:
        names = synth(Path(args.out), base, args.sequences, args.frames, args.seed, lambda i: bar.update(1),
                      patch=patch or None)
    print(f"wrote {len(names)} sequences x {args.frames} frames to {args.out}")
    return 0
