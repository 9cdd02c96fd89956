"""A synthetic maritime tracking data set in the GOT-10k layout, spread over hard conditions.

    DIR/list.txt                      one sequence name per line
    DIR/<seq>/00000001.jpg ...        frames (JPEG, fixed quality: same seed, same bytes)
    DIR/<seq>/groundtruth.txt         x,y,w,h per frame (0,0,0,0 when the target is out of view)
    DIR/<seq>/absence.label           1 when the target is out of view
    DIR/<seq>/cover.label             GOT-10k visible-ratio bins, 0 (hidden) .. 8 (fully visible)
    DIR/<seq>/cut_by_image.label      1 when the box crosses the image border
    DIR/<seq>/meta_info.ini           [METAINFO] with the condition tags (got10k-toolkit reads it)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from usvdash.config import SimSettings
from usvdash.presets import apply_preset, merge_patch
from usvdash.sim.pursuit import pursuit
from usvdash.sim.visibility import resolve
from usvdash.sim.world import World
from usvdash.types import Thrust

JPEG_QUALITY = 90
TARGET_LOOKS: list[tuple[tuple[int, int, int], tuple[int, int, int]]] = [
    ((235, 235, 235), (60, 60, 180)), ((40, 40, 40), (220, 220, 220)), ((30, 140, 230), (240, 240, 240)),
    ((150, 70, 30), (230, 230, 230)), ((235, 235, 235), (50, 140, 50)), ((60, 200, 230), (70, 70, 70)),
]
"""(hull, cabin) colours (BGR); each sequence draws one from its seed, so trackers see variety."""


def _cond(preset: str, patch: dict[str, Any] | None = None, chase: bool = True
          ) -> Callable[[SimSettings], tuple[SimSettings, bool]]:
    def make(base: SimSettings) -> tuple[SimSettings, bool]:
        s = apply_preset(base, preset)
        return (SimSettings.model_validate(merge_patch(s.model_dump(), patch)) if patch else s), chase
    return make


CONDITIONS: dict[str, Callable[[SimSettings], tuple[SimSettings, bool]]] = {
    "calm": _cond("calm", {"target": {"scenario": "line"}}),
    "moderate": _cond("moderate", {"target": {"scenario": "triangle"}}),
    "storm_dust": _cond("storm", {"target": {"scenario": "triangle"}}),
    "fog": _cond("fog", {"target": {"scenario": "circle", "start_distance_m": 18.0}}),
    "glare": _cond("glare", {"target": {"scenario": "triangle"}}),
    "distractors": _cond("moderate", {"target": {"scenario": "circle", "distractors": 4}}),
    "fast_manoeuvre": _cond("moderate", {"target": {"scenario": "evasive", "speed_m_s": 1.8,
                                                     "turn_rate_max_rad_s": 1.2, "evasive_leg_s": 1.5,
                                                     "start_distance_m": 10.0}}),
    "scale_change": _cond("calm", {"target": {"scenario": "line", "speed_m_s": 2.5, "start_distance_m": 4.0}},
                          chase=False),
}
"""Condition name -> settings maker (and whether the USV chases); the order spreads sequences."""


def cover_level(visible_fraction: float) -> int:
    """GOT-10k's cover bins: 0 = fully hidden, 1..6 = up to 15, 30, 45, 60, 75, 90 % visible,
    7 = over 90 %, 8 = fully visible."""
    if visible_fraction <= 0.0:
        return 0
    if visible_fraction >= 0.999:
        return 8
    if visible_fraction > 0.9:
        return 7
    return max(1, math.ceil(visible_fraction / 0.15 - 1e-9))


def _clock(t_s: float) -> str:
    whole = int(t_s)
    return f"{whole // 3600:02d}:{whole // 60 % 60:02d}:{whole % 60:02d}"


def write_sequence(seq_dir: Path, settings: SimSettings, seed: int, frames: int, chase: bool,
                   tags: list[str]) -> None:
    """Render one sequence into ``seq_dir`` (created)."""
    seq_dir.mkdir(parents=True, exist_ok=True)
    world = World(settings, seed=seed)
    dt = 1.0 / settings.camera.fps
    gt, absence, cover, cut = [], [], [], []
    for i in range(frames):
        frame, fraction = world.render_with_cover()
        ok = cv2.imwrite(str(seq_dir / f"{i + 1:08d}.jpg"), frame.image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise OSError(f"could not write a JPEG into '{seq_dir}'")
        b = frame.gt_box
        gt.append("0,0,0,0" if b is None else f"{b.x:.4f},{b.y:.4f},{b.w:.4f},{b.h:.4f}")
        absence.append("1" if frame.visibility == "out_of_view" else "0")
        cover.append(str(0 if b is None else cover_level(fraction)))
        cut.append("1" if frame.visibility == "partly_out_of_view" else "0")
        thrust = pursuit(world.usv, world.target, world.hull) if chase else Thrust.zero()
        world.step(thrust, dt)
    for name, lines in (("groundtruth.txt", gt), ("absence.label", absence), ("cover.label", cover),
                        ("cut_by_image.label", cut)):
        (seq_dir / name).write_text("\n".join(lines) + "\n")
    vis_m = resolve(settings.visibility.kind, settings.visibility.visibility_m)[1]
    meta = {
        "url": "synthetic://usvdash.sim",
        "begin": "00:00:00",
        "end": _clock(frames * dt),
        "anno_fps": f"{settings.camera.fps:g}Hz",
        "object_class": "boat",
        "motion_class": "sailing",
        "major_class": "watercraft",
        "root_class": "object",
        "motion_adverb": "fast" if "fast_manoeuvre" in tags else "slowly",
        "resolution": f"({settings.camera.width_px}, {settings.camera.height_px})",
        "conditions": ",".join(tags),
        "sea_state": settings.sea.state,
        "visibility": settings.visibility.kind,
        "visibility_m": f"{vis_m:g}",
        "scenario": settings.target.scenario,
        "distractors": str(settings.target.distractors),
        "target_hull_bgr": ",".join(str(c) for c in settings.target.hull_bgr),
        "seed": str(seed),
    }
    (seq_dir / "meta_info.ini").write_text("[METAINFO]\n" + "".join(f"{k}: {v}\n" for k, v in meta.items()))


def synth(out: Path, base: SimSettings, sequences: int, frames: int, seed: int,
          progress: Callable[[int], object] | None = None, patch: dict[str, Any] | None = None) -> list[str]:
    """Write ``sequences`` sequences of ``frames`` frames, cycling through CONDITIONS.

    ``patch`` (settings, e.g. ``{"sea": {"state": "rough"}}``) is merged over each condition's, so
    a training set can fix the sea state, visibility or distractors while the rest still varies.
    """
    names = []
    out.mkdir(parents=True, exist_ok=True)
    conds = list(CONDITIONS)
    for i in range(sequences):
        cond = conds[i % len(conds)]
        settings, chase = CONDITIONS[cond](base)
        if patch:
            settings = SimSettings.model_validate(merge_patch(settings.model_dump(), patch))
        seq_seed = seed * 10007 + i
        hull, cabin = TARGET_LOOKS[int(np.random.default_rng(seq_seed).integers(len(TARGET_LOOKS)))]
        settings = settings.model_copy(update={"target": settings.target.model_copy(
            update={"hull_bgr": hull, "cabin_bgr": cabin})})
        name = f"usvsim_{i + 1:04d}_{cond}"
        write_sequence(out / name, settings, seq_seed, frames, chase, [cond])
        names.append(name)
        if progress:
            progress(i)
    (out / "list.txt").write_text("\n".join(names) + "\n")
    return names
