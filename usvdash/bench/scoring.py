"""Score result files against data sets: reads only ``results/<tracker>/<seq>.txt`` and times.

Sequences: a sequence missing (or failed) for any scored tracker is left out for all of them,
as pytracking's ``skip_missing_seq`` does, so every tracker is compared on the same frames; a
tracker with no result at all is dropped and named. Speed: FPS = update frames / update time
(frame 0, the init call, is left out because it includes model set-up).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usvdash.bench import results as rf
from usvdash.bench.datasets import Sequence as Seq
from usvdash.bench.metrics import AbsentRule, Curves, Summary, by_condition, got10k_scores, score_sequences, summarize
from usvdash.errors import ConfigError


@dataclass(frozen=True, eq=False)
class TrackerScore:
    """One tracker's scores over the common sequences."""

    name: str
    summary: Summary
    curves: Curves
    fps: float
    conditions: dict[str, dict[str, Summary]]
    got10k: dict[str, float] | None = None


@dataclass(frozen=True, eq=False)
class Evaluation:
    """All trackers, the sequences they were scored on, and what was left out and why."""

    trackers: tuple[TrackerScore, ...]
    sequences: tuple[str, ...]
    excluded: dict[str, list[str]] = field(default_factory=dict)  # seq -> trackers lacking it
    dropped_trackers: tuple[str, ...] = ()
    absent: str = "pytracking"


def resolve_results_root(path: Path) -> Path:
    """Accept the run folder (holding ``results/``) or the results folder itself."""
    return path / "results" if (path / "results").is_dir() else path


def evaluate(
    results_root: Path,
    sequences: Sequence[Seq],
    trackers: Sequence[str] | None = None,
    *,
    absent: AbsentRule = "pytracking",
    with_got10k: bool = False,
) -> Evaluation:
    """Scores per tracker from the files under ``results_root`` (see module docstring)."""
    trackers = list(trackers) if trackers is not None else rf.list_trackers(results_root)
    if not trackers:
        raise ConfigError(f"no tracker results under '{results_root}' (expected <tracker>/<seq>.txt)")
    have = {t: {s.name for s in sequences if rf.box_file(results_root, t, s.name).is_file()}
            for t in trackers}
    dropped = tuple(t for t in trackers if not have[t])
    kept = [t for t in trackers if have[t]]
    if not kept:
        raise ConfigError(f"none of the {len(sequences)} sequences has results under '{results_root}' "
                          f"for: {', '.join(trackers)}")
    common = [s for s in sequences if all(s.name in have[t] for t in kept)]
    excluded = {s.name: [t for t in kept if s.name not in have[t]] for s in sequences
                if any(s.name not in have[t] for t in kept)}
    if not common:
        raise ConfigError("no sequence has results from every tracker; score them separately")
    names = [s.name for s in common]
    gts = [s.gt for s in common]
    vis = [s.visible for s in common]
    tags = {s.name: s.tags for s in common}
    scores = []
    for tracker in kept:
        preds = [rf.read_boxes_file(rf.box_file(results_root, tracker, n)) for n in names]
        try:
            curves = score_sequences(names, preds, gts, vis, absent=absent)
        except ValueError as exc:
            raise ConfigError(f"tracker '{tracker}': {exc}") from None
        g10k = got10k_scores(preds, gts, vis, [s.resolution for s in common]) if with_got10k else None
        scores.append(TrackerScore(tracker, summarize(curves), curves,
                                   _fps(results_root, tracker, names), by_condition(curves, tags), g10k))
    return Evaluation(tuple(scores), tuple(names), excluded, dropped, absent)


def _fps(results_root: Path, tracker: str, names: Sequence[str]) -> float:
    frames, seconds = 0, 0.0
    for name in names:
        times = rf.read_times(rf.time_file(results_root, tracker, name))
        if times is None or times.size < 2:
            continue
        update = times[1:]
        update = update[np.isfinite(update) & (update > 0)]
        frames += int(update.size)
        seconds += float(update.sum())
    return frames / seconds if seconds > 0 else float("nan")
