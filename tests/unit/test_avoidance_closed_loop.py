"""The live loop with the simulator's scan in it (stepped as the trials step it): the clearance holds.

``slalom``: buoys 1.4 m off the target's line from x = 27 m; a follower on that line passes a
hull's width from the first one at about t = 25 s. With avoidance the true hull-to-buoy gap stays
above the clearance; the same run with avoidance off comes closer (so the test can fail).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from usvdash.config import load_settings
from usvdash.trials import TrialSpec, run_one

SETTINGS = load_settings()
CLEARANCE_M = SETTINGS.pipeline.avoidance.clearance_m


@cache
def slalom(avoid: bool) -> dict[str, np.ndarray]:
    pipe = SETTINGS.pipeline.model_copy(update={
        "avoidance": SETTINGS.pipeline.avoidance.model_copy(update={"enabled": avoid})})
    settings = SETTINGS.model_copy(update={"pipeline": pipe})
    return run_one(TrialSpec("slalom", "calm", "lqr", "oracle", 0, 32.0), settings)


@pytest.mark.slow
def test_the_live_loop_keeps_the_clearance_from_the_buoys() -> None:
    with_avoid, without = slalom(True), slalom(False)
    assert without["ctl_clear_obstacles"].min() < CLEARANCE_M  # the scene is a real test
    assert with_avoid["ctl_avoid"].any() and not without["ctl_avoid"].any()
    assert with_avoid["ctl_clear_obstacles"].min() >= CLEARANCE_M
    assert with_avoid["ctl_clear_target"].min() >= CLEARANCE_M
    # measured 0.56 s blocked (stopping short of the first buoy) in 32 s: a short stop, not a stall
    assert with_avoid["ctl_blocked"].sum() * float(with_avoid["meta_ctl_dt_s"]) <= 2.0
    assert with_avoid["ctl_fault"].sum() == 0
