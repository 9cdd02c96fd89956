"""Closed loop, scenario ``keep-in``: the target runs out of the keep-in area and comes back.

Measured on this code (oracle tracker, calm, pid, seed 0, 100 s): the USV holds from 30.1 s, comes
no nearer than 6.5 m to the east edge (the scenario's margin is 6 m, so the target coming back
stays in the camera's view), the reason is the keep-in rule's, and it follows again from 63.3 s,
when the target's estimate is back inside. The bound checked is the issue's: never more than the
coasting distance past the edge, on the simulator's truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from usvdash.config import KEEP_IN_EDGE_AHEAD_M, load_settings
from usvdash.recording.reader import open_recording
from usvdash.trials import TrialSpec, run_one
from usvdash.trials.runner import GATE_MODES
from usvdash.trials.scenarios import sim_settings_for

SETTINGS = load_settings()
SPEC = TrialSpec("keep-in", "calm", "pid", "oracle", 0, 100.0)
HOLD = GATE_MODES.index("hold")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, np.ndarray], Path]:
    folder = tmp_path_factory.mktemp("keep_in")
    return run_one(SPEC, SETTINGS, record_dir=folder), folder


def test_the_scenario_brings_its_keep_in_area_and_settings_of_ones_own_win() -> None:
    s = sim_settings_for(SETTINGS, SPEC)
    ring = s.safety.keep_in.area["coordinates"][0]  # type: ignore[index]
    assert max(p[0] for p in ring) == SETTINGS.sim.target.start_distance_m + KEEP_IN_EDGE_AHEAD_M
    own = {"type": "Polygon", "coordinates": [[[-5, -5], [5, -5], [5, 5], [-5, 5], [-5, -5]]]}
    mine = SETTINGS.model_copy(update={"safety": SETTINGS.safety.model_copy(update={
        "keep_in": SETTINGS.safety.keep_in.model_copy(update={"area": own})})})
    assert sim_settings_for(mine, SPEC).safety.keep_in.area == own
    plain = sim_settings_for(SETTINGS, TrialSpec("line", "calm", "pid", "oracle", 0, 10.0))
    assert plain.safety.keep_in.area is None


@pytest.mark.slow
def test_the_usv_holds_before_the_edge_and_follows_again_when_the_target_is_back(
    recorded: tuple[dict[str, np.ndarray], Path],
) -> None:
    series, _ = recorded
    edge_x = SETTINGS.sim.target.start_distance_m + KEEP_IN_EDGE_AHEAD_M
    t, x, tx, gate = series["ctl_t"], series["ctl_x"], series["ctl_tx"], series["ctl_gate"]
    target_out = tx > edge_x
    assert target_out.any() and not target_out[-1]  # the target did run out, and came back
    back_in = len(tx) - int(np.argmax(target_out[::-1]))  # first period with the target back inside
    auto = GATE_MODES.index("auto")
    start = int(np.argmax(gate == HOLD))
    resumed = back_in + int(np.argmax(gate[back_in:] == auto))
    # followed, then held (zero thrust) until the target was back inside, then followed to the end
    assert np.all(gate[:start] == auto) and np.all(gate[start:resumed] == HOLD) and np.all(gate[resumed:] == auto)
    assert np.all(series["ctl_left"][start:resumed] == 0.0) and np.all(series["ctl_right"][start:resumed] == 0.0)
    assert t[resumed] - t[start] > 20.0 and 0.0 <= t[resumed] - t[back_in] < 3.0
    # it never went past the edge (the bound is its coasting distance past it)
    assert x.max() < edge_x, f"went {x.max() - edge_x:.2f} m past the edge"
    end = np.hypot(tx[-1] - x[-1], series["ctl_ty"][-1] - series["ctl_y"][-1])
    assert end < 12.0 and series["ctl_y"][-1] > 8.0  # it went after the target, north-west


@pytest.mark.slow
def test_the_recording_says_why_it_held(recorded: tuple[dict[str, np.ndarray], Path]) -> None:
    _, folder = recorded
    (path,) = sorted(folder.glob("*.mcap"))
    rec = open_recording(path)
    held = [m for _, m in rec.series["/usvdash/thrust"] if m["mode"] == "hold"]
    assert held and all(m["reason"].startswith("keep-in: ") for m in held)
    assert all(m["left_n"] == 0.0 and m["right_n"] == 0.0 for m in held)
    reasons = {m["reason"].split(":")[1].split("(")[0].strip() for m in held}
    assert any("would leave the keep-in area within its stopping distance" in r for r in reasons), reasons
    assert any("while the target is outside the keep-in area" in r for r in reasons), reasons
    events = [m.get("text", "") for _, m in rec.series["/usvdash/events"]]
    assert any(e.startswith("keep-in hold started") for e in events) and "keep-in hold ended" in events, events
