"""A recording replayed through the live loop: the recorded tracker gives the recorded boxes again,
another tracker runs on what the boat saw and is scored against the recorded ground truth.

The recording is made as ``usvdash trial`` runs the loop (stepped on the simulator's clock, faster
than real time), with the JPEGs the video socket sends, so the replay sees exactly the file's frames.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from usvdash.bench.metrics import score_sequences, summarize
from usvdash.config import load_settings
from usvdash.errors import ConfigError
from usvdash.live import LiveLoop, build_backend
from usvdash.pipeline.trackers import available
from usvdash.recording.reader import open_recording
from usvdash.recording.replay import ReplayBackend
from usvdash.recording.rerun import rerun_tracker
from usvdash.types import Box

OPERATOR = "test-operator"


def record_sim_run(folder: Path, tracker: str, duration_s: float, *, seed: int = 3, pick: bool = True) -> Path:
    settings = load_settings(None, **{"sim.sea.state": "calm", "pipeline.tracker": tracker, "api.enable_viser": False,
                                "sim.target.scenario": "circle"})
    backend: Any = build_backend(settings, seed=seed)
    loop = LiveLoop(settings, backend=backend, clock=backend.now_s)
    recorder = loop.start_recording("test", folder=folder)
    loop.acquire_lease(OPERATOR)
    loop.control_link_opened(OPERATOR)
    dt_s = 1.0 / settings.control.rate_hz
    picked = not pick
    for _ in range(int(duration_s / dt_s)):
        out = loop.perceive_once()
        if out is not None and not picked and 0.5 < out.stamp_s:
            truth = backend.truth_box()
            assert truth is not None
            loop.select_target(OPERATOR, truth)
            picked = True
        loop.heartbeat(OPERATOR)
        loop.control_once(dt_s)
    loop.stop()
    assert recorder.stats().dropped_total == 0
    files = recorder.files
    assert len(files) == 1
    return files[0]


def _need(tracker: str) -> None:
    reason = available().get(tracker, "unknown")
    if reason is not None:
        pytest.skip(f"tracker {tracker} not ready: {reason}")


@pytest.fixture(scope="module")
def nanotrack_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    _need("nanotrack")
    return record_sim_run(tmp_path_factory.mktemp("rec"), "nanotrack", 6.0)


def test_the_recorded_tracker_reproduces_the_recorded_boxes(nanotrack_recording: Path) -> None:
    rerun = rerun_tracker(nanotrack_recording)
    assert rerun.tracker == "nanotrack"
    tracked = rerun.tracked
    assert tracked.sum() >= 120  # ~5.5 s at 30 fps
    ious = rerun.iou_with_recorded()
    assert ious.min() > 0.99, f"worst IoU {ious.min():.4f} at frame {int(np.argmin(ious))}"
    assert rerun.thrust_n.shape[0] > 0


def test_another_tracker_runs_on_the_recording_and_is_scored_against_its_truth(nanotrack_recording: Path) -> None:
    _need("vittrack")
    rerun = rerun_tracker(nanotrack_recording, "vittrack")
    assert rerun.tracker == "vittrack" and rerun.recorded_tracker == "nanotrack"
    tracked = rerun.tracked & ~np.isnan(rerun.truth).any(axis=1)
    gt = rerun.truth[tracked]
    pred = np.nan_to_num(rerun.replayed[tracked])
    summary = summarize(score_sequences(["rec"], [pred], [gt]))
    assert summary.auc > 50.0  # the simulator's boat in a calm sea: any working tracker follows it
    assert set(rerun.verdicts[int(np.argmax(tracked)):]) <= {"tracking", "doubtful", "lost"}


def test_a_recording_is_a_frame_source_and_a_nav_source(tmp_path: Path) -> None:
    path = record_sim_run(tmp_path, "csrt", 1.5)
    rec = open_recording(path)
    backend = ReplayBackend(rec, stepped=True)
    first = backend.frames.read()
    assert first is not None and first.image.shape == (480, 640, 3) and first.gt_box is not None
    assert backend.frames.read() is None  # the next is not due yet: never queued, never early
    backend.advance(backend.open_loop_actuator.last, 1.0)
    nav = backend.nav.read(backend.now_s())
    assert nav.healthy and nav.age_s("attitude") is not None
    n = 1
    while backend.frames.read() is not None:
        n += 1
    assert n == rec.frame_index_at(1.0) + 1
    backend.seek(0.0)  # back to the start: the frames come again
    assert backend.frames.read() is not None
    assert isinstance(Box(*first.gt_box.as_tuple()), Box)
    # the same through the registries (pipeline.source / pipeline.nav: recording), on the wall clock
    from usvdash.pipeline.nav import make_nav
    from usvdash.pipeline.sources import make_source

    frames = make_source("recording", path=str(path))
    assert frames.read() is not None and not frames.ended
    assert make_nav("recording", path=str(path)).read(0.5).healthy
    frames.close()
    with pytest.raises(ConfigError, match="not found"):
        make_source("recording", path=str(tmp_path / "missing.mcap"))


def test_export_writes_otb_sequences_and_bench_reads_a_recording(nanotrack_recording: Path, tmp_path: Path) -> None:
    from usvdash.bench.datasets import load_dataset
    from usvdash.cli import main
    from usvdash.recording.export import export_otb

    rec = open_recording(nanotrack_recording)
    exported = export_otb(rec, tmp_path / "otb")
    assert len(exported) == 1 and exported[0].labels == "simulator truth"
    seq = load_dataset(tmp_path / "otb", "otb").sequences[0]
    first = next(i for i, f in enumerate(rec.frames) if f.record.init_box is not None)
    assert len(seq) == len(rec.frames) - first
    # the first row is the operator's pick
    assert np.allclose(seq.gt[0], np.asarray(rec.frames[first].record.init_box, float), atol=0.01)
    assert np.allclose(seq.gt[5], np.asarray(rec.frames[first + 5].record.truth_box, float), atol=0.01)
    assert seq.frames[0].read_bytes() == rec.frames[first].jpeg  # the JPEG as recorded
    out = tmp_path / "bench"
    assert main(["bench", "--tracker", "nanotrack", "--dataset", str(nanotrack_recording), "--out", str(out),
                 "--workers", "0", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "nanotrack" in json.dumps(summary)


def test_the_live_loop_runs_another_tracker_on_a_played_recording_open_loop(tmp_path: Path) -> None:
    import time

    from usvdash.recording.rerun import recording_settings
    from usvdash.recording.rerun_live import OPEN_LOOP, ReplayLoop

    path = record_sim_run(tmp_path, "csrt", 3.0, pick=False)
    rec = open_recording(path)
    settings = recording_settings(rec).model_copy()
    loop = ReplayLoop(settings, rec, speed=1.0)
    loop.start()
    try:
        deadline = time.monotonic() + 20
        while loop.frame_size() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        latest = loop.core.latest
        assert latest is not None and latest.truth_box is not None
        loop.select_target("op", latest.truth_box)
        while not loop.perception.target_selected and time.monotonic() < deadline:
            time.sleep(0.02)
        seq0 = latest.seq
        while (loop.core.latest is None or loop.core.latest.seq < seq0 + 10) and time.monotonic() < deadline:
            time.sleep(0.02)
        status = loop.status()
        assert OPEN_LOOP in (status["fault"] or "")
        assert status["track_state"] in ("tracking", "doubtful")
        assert loop.replay_state()["mode"] == "rerun"
        state = loop.replay_control(seek_s=0.5, playing=False)
        assert abs(state["t_s"] - 0.5) < 1e-6 and state["playing"] is False
        assert not loop.perception.target_selected  # a seek forgets the target
    finally:
        loop.stop()
