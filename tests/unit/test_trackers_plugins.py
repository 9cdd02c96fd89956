"""Plug-ins: the worked example in examples/plugin_tracker is discovered through the
``usvdash.trackers`` entry-point group (a dist-info made from its pyproject.toml) and tracks a boat
the simulator rendered."""

from __future__ import annotations

import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from usvdash.bench.datasets import load_dataset
from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import available, make_tracker
from usvdash.pipeline.trackers.plugins import GROUP
from usvdash.pipeline.trackers.quick_eval import read_frames
from usvdash.pipeline.trackers.registry import describe
from usvdash.types import Box

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "plugin_tracker"


def _install_dist_info(site: Path, pyproject: Path) -> str:
    """What ``pip install`` writes for the entry points: METADATA + entry_points.txt."""
    project = tomllib.loads(pyproject.read_text())["project"]
    eps = project["entry-points"][GROUP]
    dist = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n"
        f"Summary: {project['description']}\n"
    )
    (dist / "entry_points.txt").write_text(f"[{GROUP}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()))
    return next(iter(eps))


@pytest.fixture()
def plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    name = _install_dist_info(tmp_path / "site", EXAMPLE / "pyproject.toml")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.syspath_prepend(str(EXAMPLE))
    yield name
    sys.modules.pop("usvdash_plugin_example", None)


def test_example_is_discovered_without_import(plugin: str) -> None:
    assert plugin == "pytracking_example"
    assert available()[plugin] is None
    row = next(r for r in describe() if r["name"] == plugin)
    assert "pytracking" in row["description"] and row["origin"].startswith("plug-in usvdash-plugin-example")
    assert "usvdash_plugin_example" not in sys.modules  # listing imported nothing


def test_example_runs_on_rendered_frames(plugin: str, rendered_sequences: Path) -> None:
    seq = next(s for s in load_dataset(rendered_sequences, "got10k").sequences if "fast_manoeuvre" in s.name)
    frames, gt = list(read_frames(seq.frames)), seq.gt
    tracker = make_tracker(plugin)
    # The example's adapter (not imported here: discovery must stay import-free); no pytracking here.
    assert type(tracker.impl).__name__ == "StandInTracker"  # type: ignore[attr-defined]
    tracker.init(frames[0], Box(*gt[0]))
    results = [tracker.update(f) for f in frames[1:]]
    ious = [r.box.iou(Box(*g)) if r.box else 0.0 for r, g in zip(results, gt[1:], strict=True)]
    # The boat turns across the image: a box left where it started scores 0.48; the example: 0.79.
    assert np.mean([Box(*gt[0]).iou(Box(*g)) for g in gt[1:]]) < 0.6
    assert np.mean(ious) > 0.6
    with pytest.raises(ConfigError, match="outside the 640 x 480 frame"):
        tracker.init(frames[0], Box(600, 10, 100, 50))
    with pytest.raises(ConfigError, match="no parameter"):
        make_tracker(plugin, tracker_nam="dimp")


def test_missing_plugin_module_is_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    dist = site / "ghost-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: ghost\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{GROUP}]\nghost = ghost_tracker_pkg:make\n")
    monkeypatch.syspath_prepend(str(site))
    assert "ghost_tracker_pkg not importable" in (available()["ghost"] or "")
    with pytest.raises(ConfigError, match=r"tracker 'ghost' \(plug-in ghost\) cannot be loaded"):
        make_tracker("ghost")
