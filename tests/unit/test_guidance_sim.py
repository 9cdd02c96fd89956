"""Guidance conventions against the simulator's own camera: the signs of roll, pitch and bearing."""

from __future__ import annotations

import math

import numpy as np

from usvdash.config import load_settings
from usvdash.pipeline.guidance import pixel_bearing
from usvdash.presets import apply_preset
from usvdash.sim.world import World
from usvdash.types import Thrust


def test_attitude_compensation_matches_the_simulated_camera() -> None:
    """In a rough sea (roll up to ~5 deg) the compensated bearing beats the raw one, and the
    compensation with flipped signs is worse than none: the conventions agree with the sim."""
    base = apply_preset(load_settings().sim, "storm")
    sim = base.model_copy(update={
        "sea": base.sea.model_copy(update={"severity": 8.0}),
        "target": base.target.model_copy(update={"scenario": "circle", "start_distance_m": 6.0}),
    })
    world = World(sim, seed=0)
    errors: dict[str, list[float]] = {"compensated": [], "raw": [], "flipped": []}
    for _ in range(400):
        world.step(Thrust(0.0, 0.0), 0.05)
        box, vis = world.ground_truth_box()
        if box is None or vis != "visible":
            continue
        usv, tgt = world.usv, world.target
        true = math.remainder(math.atan2(tgt.y_m - usv.y_m, tgt.x_m - usv.x_m) - usv.psi_rad, 2 * math.pi)
        cx, cy = box.center
        k = world.intrinsics
        errors["compensated"].append(pixel_bearing(cx, cy, k, usv.roll_rad, usv.pitch_rad) - true)
        errors["raw"].append(pixel_bearing(cx, cy, k) - true)
        errors["flipped"].append(pixel_bearing(cx, cy, k, -usv.roll_rad, -usv.pitch_rad) - true)
    assert len(errors["raw"]) > 100
    rms = {name: float(np.sqrt(np.mean(np.square(e)))) for name, e in errors.items()}
    assert rms["compensated"] < rms["raw"] < rms["flipped"], rms
    assert rms["compensated"] < 0.02  # ~1 degree: the box centre sits close to the boat's bearing


def test_target_right_of_centre_has_negative_bearing_in_the_sim() -> None:
    sim = load_settings().sim
    sim = sim.model_copy(update={"target": sim.target.model_copy(update={"scenario": "line"})})
    world = World(sim, seed=0)
    world.step(Thrust(0.0, 20.0), 1.5)  # turn left: the target moves right in the image
    box, _ = world.ground_truth_box()
    assert box is not None and box.center[0] > world.intrinsics.cx_px
    assert pixel_bearing(*box.center, world.intrinsics) < 0
    usv, tgt = world.usv, world.target
    assert math.remainder(math.atan2(tgt.y_m - usv.y_m, tgt.x_m - usv.x_m) - usv.psi_rad, 2 * math.pi) < 0
