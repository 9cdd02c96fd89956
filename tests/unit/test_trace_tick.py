"""tools/trace_tick.py traces a real tick on the simulator: the loop's files run and calls cross them."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("trace_tick", ROOT / "tools" / "trace_tick.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["trace_tick"] = module  # dataclasses resolve the module's annotations through it
    spec.loader.exec_module(module)
    return module


def test_one_tick_on_the_simulator_names_its_files_and_hops() -> None:
    tool = _tool()
    world = tool.sim_world()
    try:
        tool.warm_up(world, periods=20)
        result = tool.trace_tick(world, with_files=True)
    finally:
        world.close()
    frame, period, tick = result["frame"], result["period"], result["tick"]
    assert "usvdash/live.py" in frame["file_list"] and "usvdash/live.py" in period["file_list"]
    assert any("trackers" in f for f in frame["file_list"])  # the tracker ran on the frame
    assert any(f.startswith("usvdash/control/") for f in period["file_list"])  # and the controller
    assert tick["files"] == len(set(frame["file_list"]) | set(period["file_list"]))
    assert tick["cross_file_hops"] == frame["cross_file_hops"] + period["cross_file_hops"] > 0
