"""Run trackers over sequences, one task per (tracker, sequence), in-process or on Dask distributed.

A task reads the frames itself (workers need the data set path), initialises the tracker on
frame 0 with the ground truth, updates it on every later frame, and returns the boxes and the
per-frame times; the client writes the result files (results.py). So an existing cluster
(``--scheduler tcp://HOST:PORT``) needs the data set, not a shared output folder.
Finished sequences are skipped (resume); a crash on one sequence is returned as its
traceback, written to ``<seq>.failed.txt`` and counted, and the run goes on.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from tqdm import tqdm

from usvdash.bench import results as rf
from usvdash.bench.datasets import Sequence as Seq
from usvdash.errors import ConfigError
from usvdash.types import Box, TrackResult


class Tracker(Protocol):
    def init(self, frame: np.ndarray, box: Box) -> None: ...
    def update(self, frame: np.ndarray) -> TrackResult: ...


TrackerFactory = Callable[[str], Tracker]
"""``name -> fresh tracker``; the default builds it from usvdash's tracker registry."""


def parse_tracker_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``name`` or ``name@key=value,key=value`` -> (name, params); values are YAML scalars.

    The whole spec names the result folder, so ``nanotrack3@reacquire=false`` and ``nanotrack3``
    are two entries of the same table.
    """
    import yaml

    name, _, rest = spec.partition("@")
    params: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--tracker {spec!r}: parameter {item!r} must be key=value (name@key=value,...)")
        params[key.strip()] = yaml.safe_load(value)
    return name, params


def split_tracker_specs(text: str) -> list[str]:
    """``"a,b@k=1,j=2,c"`` -> ``["a", "b@k=1,j=2", "c"]``: an item with ``=`` and no ``@`` is one more
    parameter of the spec before it (a tracker name has no ``=``)."""
    specs: list[str] = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        if specs and "=" in item and "@" not in item and "@" in specs[-1]:
            specs[-1] += "," + item
        else:
            specs.append(item)
    return specs


def registry_factory(name: str) -> Tracker:
    """A tracker from ``usvdash.pipeline.trackers.make_tracker`` (imported in the worker).

    ``name`` may carry parameters: ``nanotrack3@reacquire=false`` (``parse_tracker_spec``);
    ``calibrated=false`` keeps the family's raw score (``make_tracker``).
    """
    from usvdash.pipeline.trackers import make_tracker

    tracker, params = parse_tracker_spec(name)
    return make_tracker(tracker, **params)


def check_tracker_names(names: Sequence[str]) -> None:
    """Unknown names (and parameters) fail before any work starts (UnknownNameError lists the choices)."""
    try:
        from usvdash.pipeline.trackers import available
    except ImportError:
        return
    from usvdash.errors import check_choice

    choices = available()
    for spec in names:
        name, params = parse_tracker_spec(spec)
        params.pop("calibrated", None)
        check_choice("tracker", name, choices)
        if params and not (isinstance(choices, dict) and choices.get(name)):
            from usvdash.pipeline.trackers.registry import TRACKERS

            TRACKERS.validate(name, params)
        reason = choices.get(name) if isinstance(choices, dict) else None
        if reason:
            raise ConfigError(f"tracker '{name}' is not usable here: {reason}")


@dataclass(frozen=True)
class SequenceOutcome:
    """What one task returns: boxes ``(N, 4)`` and times ``(N,)`` s, or the traceback."""

    tracker: str
    sequence: str
    boxes: np.ndarray | None = None
    times_s: np.ndarray | None = None
    error: str | None = None
    lost_frames: int = 0
    scores: np.ndarray | None = None
    """``(N,)`` the tracker's score per frame (1 on frame 0; ``NO_SCORE`` -1 when it has none)."""


def track_sequence(tracker_name: str, seq: Seq, factory: TrackerFactory = registry_factory) -> SequenceOutcome:
    """Run one tracker over one sequence; never raises (a crash becomes ``error``)."""
    import cv2

    try:
        # OpenCV's cv::theRNG() is per thread and carries over between tasks; reseed it so a tracker
        # drawing from it does not depend on which worker ran what before. (OpenCV's MIL is
        # non-deterministic even so: two runs in one thread differ.)
        cv2.setRNGSeed(0)
        boxes = np.zeros((len(seq), 4))
        times = np.zeros(len(seq))
        scores = np.ones(len(seq))
        x, y, w, h = (float(v) for v in seq.gt[0])
        if not (w > 0 and h > 0):
            raise ValueError(f"{seq.name}: first ground-truth box {seq.gt[0].tolist()} has no size")
        tracker = factory(tracker_name)
        lost = 0
        for i, path in enumerate(seq.frames):
            frame = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if frame is None:
                raise OSError(f"cannot read frame {path}")
            t0 = time.perf_counter()
            if i == 0:
                tracker.init(frame, Box(x, y, w, h))
                result_box: Box | None = Box(x, y, w, h)
            else:
                result = tracker.update(frame)
                result_box, scores[i] = result.box, result.score
            times[i] = time.perf_counter() - t0
            if result_box is not None and result_box.is_finite():
                boxes[i] = result_box.as_tuple()
            else:
                lost += 1  # written as 0,0,0,0: the metrics reuse the previous box (pytracking)
        return SequenceOutcome(tracker_name, seq.name, boxes, times, None, lost, scores)
    except Exception:  # noqa: BLE001 - recorded per sequence, the run goes on
        return SequenceOutcome(tracker_name, seq.name, error=traceback.format_exc())


@dataclass
class RunReport:
    """Counts of a run: done now, skipped (already finished), failed (with their traceback files)."""

    done: list[tuple[str, str]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    failed: dict[tuple[str, str], Path] = field(default_factory=dict)
    wall_s: float = 0.0


LOOPBACK = "127.0.0.1"


@contextmanager
def dask_client(workers: int, scheduler: str | None, processes: bool) -> Iterator[Any]:
    """A client on ``scheduler``, or on a LocalCluster of ``workers`` that is closed on exit.

    The scheduler's HTTP server starts even with the dashboard off, on 0.0.0.0:8787 by default;
    ``127.0.0.1:0`` keeps it on loopback and on a free port, so two runs do not collide. The
    scheduler and workers too listen on loopback over TCP: by default Dask binds the address it
    finds by routing towards a public host, which a machine without a network (or one that must not
    expose a scheduler) does not have.
    """
    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler, timeout="10s") as client:
            yield client
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes, host=LOOPBACK,
                      protocol="tcp://", dashboard_address=f"{LOOPBACK}:0", silence_logs=40) as cluster, \
            Client(cluster) as client:
        yield client


def run_benchmark(
    trackers: Sequence[str],
    sequences: Sequence[Seq],
    out_dir: Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    processes: bool = False,
    factory: TrackerFactory = registry_factory,
    progress: bool = True,
) -> RunReport:
    """Run every tracker over every sequence, writing ``out_dir/results/<tracker>/<seq>.txt``.

    Args:
        trackers: tracker names (passed to ``factory``).
        sequences: from one or more data sets (names must be unique).
        out_dir: run folder; results go to ``out_dir/results``.
        workers: 0 runs in this process without Dask; N >= 1 starts a Dask LocalCluster of N
            single-threaded workers (threads unless ``processes``).
        scheduler: ``tcp://HOST:PORT`` of an existing Dask scheduler (``workers`` is then unused).
        factory: ``name -> tracker``; tests pass their own.
        progress: show a tqdm bar.
    """
    if workers < 0:
        raise ConfigError(f"--workers must be >= 0, got {workers}")
    names = [s.name for s in sequences]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(f"sequence names repeat across data sets: {', '.join(dup)}; "
                          "benchmark those data sets in separate --out folders")
    results_root = out_dir / "results"
    report = RunReport()
    todo: list[tuple[str, Seq]] = []
    for tracker in trackers:
        for seq in sequences:
            if rf.is_finished(results_root, tracker, seq.name, len(seq)):
                report.skipped.append((tracker, seq.name))
            else:
                todo.append((tracker, seq))
    t0 = time.perf_counter()
    bar = tqdm(total=len(todo), desc="bench", unit="seq", disable=not progress or not todo)

    def record(outcome: SequenceOutcome) -> None:
        key = (outcome.tracker, outcome.sequence)
        if outcome.error is not None or outcome.boxes is None or outcome.times_s is None:
            report.failed[key] = rf.write_failure(results_root, *key, outcome.error or "no result")
        else:
            rf.write_result(results_root, *key, outcome.boxes, outcome.times_s, outcome.scores)
            report.done.append(key)
        bar.set_postfix_str(f"{outcome.tracker}/{outcome.sequence}", refresh=False)
        bar.update(1)

    try:
        if todo and workers == 0 and not scheduler:
            for tracker, seq in todo:
                record(track_sequence(tracker, seq, factory))
        elif todo:
            from distributed import as_completed

            with dask_client(workers, scheduler, processes) as client:
                futures = [client.submit(track_sequence, tracker, seq, factory, pure=False,
                                         key=f"track-{tracker}-{seq.name}-{time.time_ns()}")
                           for tracker, seq in todo]
                for future in as_completed(futures):
                    record(future.result())
    finally:
        bar.close()
    report.wall_s = time.perf_counter() - t0
    return report
