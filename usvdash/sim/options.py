"""Command-line choices for the simulator (scenario, sea, visibility, preset, resolution) and
their validation into ``SimSettings``, shared by ``sim``, ``dataset synth`` and ``sheet``.

``--sea`` takes the same preset names in every command (``serve``, ``sim``, ``trial``): calm, moderate,
rough (the three sea states, with their wind and visibility), storm, fog, glare.
Errors name the option, the bad value and what is allowed, e.g.
"sea 'choppy' unknown; choose one of: calm, fog, glare, moderate, rough, storm".
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from usvdash.errors import ConfigError, check_choice
from usvdash.presets import (
    PRESETS,
    VISIBILITY_NAMES,
    apply_preset,
    merge_patch,
    scenario_help,
    scenario_names,
    sea_help,
)

if TYPE_CHECKING:  # the settings and the simulator load in world_settings(): --help stays light
    from usvdash.config import SimSettings

WIDTH_RANGE = (64, 1920)
HEIGHT_RANGE = (48, 1080)


def add_world_arguments(parser: argparse.ArgumentParser) -> None:
    """The options every simulator command shares."""
    parser.add_argument("--sea", help=sea_help())
    parser.add_argument("--preset", help="the same as --sea (kept for old scripts)")
    parser.add_argument("--scenario", help=f"target path: {scenario_help()}")
    parser.add_argument("--visibility", help=f"visibility: {', '.join(VISIBILITY_NAMES)}")
    parser.add_argument("--visibility-m", type=float, help="visibility in metres (default: the kind's)")
    parser.add_argument("--seed", type=int, help="world seed (default: sim.seed)")
    parser.add_argument("--width", type=int, help=f"image width, {WIDTH_RANGE[0]}..{WIDTH_RANGE[1]} px")
    parser.add_argument("--height", type=int, help=f"image height, {HEIGHT_RANGE[0]}..{HEIGHT_RANGE[1]} px")


def check_resolution(width_px: int | None, height_px: int | None) -> None:
    for name, value, (lo, hi) in (("--width", width_px, WIDTH_RANGE), ("--height", height_px, HEIGHT_RANGE)):
        if value is not None and not lo <= value <= hi:
            raise ConfigError(f"{name} must be in {lo}..{hi} px, got {value}")


def check_duration(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be a number of seconds > 0, got {value}")
    return value


def check_world_arguments(args: argparse.Namespace) -> None:
    """The names and sizes of ``add_world_arguments``, checked before the settings load, so a bad
    option is refused at once (``world_settings`` checks them against the simulator again)."""
    check_resolution(getattr(args, "width", None), getattr(args, "height", None))
    sea, preset = getattr(args, "sea", None), getattr(args, "preset", None)
    if sea is not None and preset is not None and sea != preset:
        raise ConfigError(f"--sea {sea} and --preset {preset} disagree; --preset is the same as --sea: give one")
    for kind, value, names in (("sea", sea, PRESETS), ("preset", preset, PRESETS),
                               ("scenario", getattr(args, "scenario", None), scenario_names()),
                               ("visibility", getattr(args, "visibility", None), VISIBILITY_NAMES)):
        if value is not None:
            check_choice(kind, value, names)


def world_settings(base: SimSettings, args: argparse.Namespace) -> SimSettings:
    """``base`` with the preset, then the explicit options, applied and validated."""
    from pydantic import ValidationError

    from usvdash.config import SimSettings, format_validation_error
    from usvdash.sim.target import SCENARIOS
    from usvdash.sim.visibility import VISIBILITIES

    check_world_arguments(args)
    settings = base
    sea, preset = getattr(args, "sea", None), getattr(args, "preset", None)
    if sea is not None:
        settings = apply_preset(settings, check_choice("sea", sea, PRESETS))
    elif preset:
        settings = apply_preset(settings, preset)
    patch: dict[str, Any] = {}
    if getattr(args, "scenario", None) is not None:
        patch["target"] = {"scenario": check_choice("scenario", args.scenario, SCENARIOS)}
    if getattr(args, "visibility", None) is not None or getattr(args, "visibility_m", None) is not None:
        vis: dict[str, Any] = {}
        if getattr(args, "visibility", None) is not None:
            vis["kind"] = check_choice("visibility", args.visibility, VISIBILITIES)
            vis["visibility_m"] = None
        if getattr(args, "visibility_m", None) is not None:
            if not (math.isfinite(args.visibility_m) and args.visibility_m > 0):
                raise ConfigError(f"--visibility-m must be > 0 m, got {args.visibility_m}")
            vis["visibility_m"] = args.visibility_m
        patch["visibility"] = vis
    cam: dict[str, Any] = {}
    if getattr(args, "width", None) is not None:
        cam["width_px"] = args.width
    if getattr(args, "height", None) is not None:
        cam["height_px"] = args.height
    if cam:
        patch["camera"] = cam
    if getattr(args, "seed", None) is not None:
        patch["seed"] = args.seed
    try:
        return SimSettings.model_validate(merge_patch(settings.model_dump(), patch))
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from None
