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
from usvdash.trials.metrics import compute_metrics
from usvdash.trials.runner import GATE_MODES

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


@cache
def overtaken(range_follow_s: float) -> dict[str, np.ndarray]:
    safety = SETTINGS.safety.model_copy(update={"range_follow_s": range_follow_s})
    return run_one(TrialSpec("overtaken", "calm", "pid", "oracle", 0, 60.0),
                   SETTINGS.model_copy(update={"safety": safety}))


@pytest.mark.slow
def test_a_detour_that_turns_the_camera_off_the_target_follows_its_lidar_track_back() -> None:
    """``overtaken``: giving way to the vessel coming up from the starboard quarter turns the bow
    60+ deg off the target at about t = 47 s. The LiDAR's track of the target steers the bow back
    and the camera confirms it; without that rule the same run holds, pointing away."""
    mode = {name: i for i, name in enumerate(GATE_MODES)}
    ranged = overtaken(SETTINGS.safety.range_follow_s)
    gate = ranged["ctl_gate"]
    assert (gate == mode["range"]).any(), "the detour must take the camera off the target"
    assert not (gate == mode["hold"]).any()
    last_range = int(np.flatnonzero(gate == mode["range"])[-1])
    assert (gate[last_range:] == mode["auto"]).any(), "following on the camera again after it"
    assert gate[-1] == mode["auto"]
    assert ranged["ctl_clear_target"].min() >= CLEARANCE_M
    assert ranged["ctl_clear_vessels"].min() >= CLEARANCE_M
    held = overtaken(0.0)["ctl_gate"]
    assert (held == mode["hold"]).any() and held[-1] == mode["hold"]
    # the trial metrics say the same
    m_ranged, m_held = compute_metrics(ranged), compute_metrics(overtaken(0.0))
    assert m_ranged["following_end"] == 1.0 and m_held["following_end"] == 0.0
    assert m_ranged["range_follow_time_s"] == pytest.approx(
        float((gate == mode["range"]).sum() * ranged["meta_ctl_dt_s"]))
    assert m_ranged["range_follow_time_s"] > 0 and m_held["range_follow_time_s"] == 0.0


@cache
def with_detour(scene: str, detour: bool) -> dict[str, np.ndarray]:
    pipe = SETTINGS.pipeline.model_copy(update={
        "avoidance": SETTINGS.pipeline.avoidance.model_copy(update={"detour": detour})})
    return run_one(TrialSpec(scene, "calm", "pid", "oracle", 0, 60.0), SETTINGS.model_copy(update={"pipeline": pipe}))


def pier(detour: bool) -> dict[str, np.ndarray]:
    return with_detour("pier", detour)


@pytest.mark.slow
def test_the_way_round_the_pier_end_brings_the_target_back_into_view() -> None:
    """``pier``: the target turns north along the pier's far side. The velocity-obstacle law alone
    waits in the corner the pier makes, seeing the target over it until it leaves the view (a
    hold); the detour planner takes the boat round the pier's end, the camera off the target for
    a while, and it follows on the camera again beyond."""
    mode = {name: i for i, name in enumerate(GATE_MODES)}
    round_ = pier(True)
    gate = round_["ctl_gate"]
    assert not (gate == mode["hold"]).any()
    assert (gate != mode["auto"]).any(), "rounding the end takes the camera off the target"
    assert gate[-1] == mode["auto"] and compute_metrics(round_)["following_end"] == 1.0
    assert round_["ctl_clear_obstacles"].min() >= CLEARANCE_M
    assert round_["ctl_clear_target"].min() >= CLEARANCE_M
    x_end = float(round_["ctl_x"].max())
    assert x_end > 36.0 + 0.85  # east of the pier (its east face at x = 36 m)
    held = pier(False)
    assert (held["ctl_gate"] == mode["hold"]).any() and held["ctl_gate"][-1] == mode["hold"]
    assert float(held["ctl_x"].max()) < 34.0  # never past the pier's west face
    assert compute_metrics(held)["following_end"] == 0.0


@pytest.mark.slow
def test_a_stall_behind_the_moored_hulls_is_gone_round() -> None:
    """``gap``: the target passes between two moored hulls 3 m apart (x 30.5-35.5 m), too narrow for
    us with the clearance. The law alone stops in front of the gap and watches the target run away
    (on the camera all along: "following", 20 m and more behind); after ``wait_s`` of that the
    detour takes the boat round a hull, and it follows beyond at the stand-off."""
    mode = {name: i for i, name in enumerate(GATE_MODES)}
    round_, alone = with_detour("gap", True), with_detour("gap", False)
    for run in (round_, alone):
        assert run["ctl_clear_obstacles"].min() >= CLEARANCE_M and run["ctl_clear_target"].min() >= CLEARANCE_M
    assert float(alone["ctl_x"].max()) < 30.5  # never past the hulls
    assert float(round_["ctl_x"].max()) > 35.5 + 0.85
    assert not (round_["ctl_gate"] == mode["hold"]).any() and round_["ctl_gate"][-1] == mode["auto"]

    def range_end_m(run: dict[str, np.ndarray]) -> float:
        return float(np.hypot(run["ctl_tx"][-1] - run["ctl_x"][-1], run["ctl_ty"][-1] - run["ctl_y"][-1]))

    assert range_end_m(round_) < 12.0 < 20.0 < range_end_m(alone)
