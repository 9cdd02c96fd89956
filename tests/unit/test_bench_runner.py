"""Runner: result files, resume, crash isolation, and the same numbers in-process and on Dask."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from usvdash.bench import cli as bench_cli
from usvdash.bench.datasets import Sequence, load_dataset
from usvdash.bench.runner import parse_tracker_spec, run_benchmark, split_tracker_specs
from usvdash.bench.scoring import evaluate
from usvdash.errors import ConfigError
from usvdash.types import Box, TrackResult


class TemplateTracker:
    """A real (tiny) tracker: normalized cross-correlation of the first patch, in a search window."""

    def __init__(self, search_px: int = 12) -> None:
        self.search_px = search_px

    def init(self, frame: np.ndarray, box: Box) -> None:
        x, y, w, h = (int(round(v)) for v in box.as_tuple())
        self.template = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)[y:y + h, x:x + w]
        self.box = Box(x, y, w, h)

    def update(self, frame: np.ndarray) -> TrackResult:
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        th, tw = self.template.shape
        x0 = max(0, int(self.box.x) - self.search_px)
        y0 = max(0, int(self.box.y) - self.search_px)
        window = gray[y0:int(self.box.y) + th + self.search_px, x0:int(self.box.x) + tw + self.search_px]
        if window.shape[0] < th or window.shape[1] < tw:
            return TrackResult(None, 0.0, False)
        scores = cv2.matchTemplate(window, self.template, cv2.TM_CCOEFF_NORMED)
        _, best, _, (bx, by) = cv2.minMaxLoc(scores)
        self.box = Box(x0 + bx, y0 + by, tw, th)
        return TrackResult(self.box, float(best), True)


class CrashOnWideFrames(TemplateTracker):
    def update(self, frame: np.ndarray) -> TrackResult:
        if frame.shape[1] > 160:
            raise RuntimeError("boom: this tracker cannot handle wide frames")
        return super().update(frame)


def factory(name: str) -> TemplateTracker:
    if name == "template":
        return TemplateTracker()
    if name == "wide_crash":
        return CrashOnWideFrames()
    if name == "still":  # never moves: a weak but valid tracker
        return TemplateTracker(search_px=0)
    from usvdash.pipeline.trackers import make_tracker

    return make_tracker(name)  # type: ignore[return-value]


def write_got10k(root: Path, sizes: list[tuple[int, int]], frames: int = 20, seed: int = 0) -> Path:
    """Moving textured box over noise, GOT-10k layout, condition tags in meta_info.ini."""
    rng = np.random.default_rng(seed)
    for k, (w_px, h_px) in enumerate(sizes):
        seq = root / f"seq{k}"
        seq.mkdir(parents=True)
        texture = rng.integers(0, 255, (14, 20, 3), dtype=np.uint8)
        rows = []
        for i in range(frames):
            img = rng.integers(60, 90, (h_px, w_px, 3), dtype=np.uint8)
            x, y = 20 + 2 * i + k, 30 + i // 2
            img[y:y + 14, x:x + 20] = texture
            cv2.imwrite(str(seq / f"{i + 1:08d}.png"), img)
            rows.append(f"{x},{y},20,14")
        (seq / "groundtruth.txt").write_text("\n".join(rows) + "\n")
        (seq / "meta_info.ini").write_text(f"[METAINFO]\nvisibility: {'fog' if k % 2 else 'clear'}\n")
    return root


@pytest.fixture
def small_set(tmp_path: Path) -> list[Sequence]:
    return list(load_dataset(write_got10k(tmp_path / "data", [(160, 120), (160, 120), (200, 120)])).sequences)


def test_results_in_pytracking_format_and_resume(tmp_path: Path, small_set: list[Sequence]) -> None:
    out = tmp_path / "run"
    report = run_benchmark(["template"], small_set, out, workers=0, factory=factory, progress=False)
    assert len(report.done) == 3 and not report.failed and not report.skipped
    rows = (out / "results" / "template" / "seq0.txt").read_text().split()
    assert len(rows) == 20 and rows[0] == "20.000,30.000,20.000,14.000"
    times = np.loadtxt(out / "results" / "template" / "seq0_time.txt")
    assert times.shape == (20,) and (times > 0).all()
    ev = evaluate(out / "results", small_set)
    assert ev.trackers[0].summary.auc > 80  # the template tracker follows the box
    assert set(ev.trackers[0].conditions["visibility"]) == {"clear", "fog"}
    (out / "results" / "template" / "seq1.txt").unlink()
    again = run_benchmark(["template"], small_set, out, workers=0, factory=factory, progress=False)
    assert again.done == [("template", "seq1")] and len(again.skipped) == 2


def test_crash_on_one_sequence_is_recorded_and_run_goes_on(tmp_path: Path, small_set: list[Sequence]) -> None:
    out = tmp_path / "run"
    report = run_benchmark(["wide_crash", "template"], small_set, out, workers=0, factory=factory,
                           progress=False)
    assert list(report.failed) == [("wide_crash", "seq2")]
    assert "boom: this tracker cannot handle wide frames" in report.failed[("wide_crash", "seq2")].read_text()
    assert len(report.done) == 5
    ev = evaluate(out / "results", small_set)
    assert ev.sequences == ("seq0", "seq1") and ev.excluded == {"seq2": ["wide_crash"]}
    with pytest.raises(ConfigError, match="repeat across data sets"):
        run_benchmark(["template"], small_set + small_set[:1], out, workers=0, factory=factory)


def _serial_and_dask(tmp_path: Path, trackers: list[str], seqs: list[Sequence]) -> None:
    run_benchmark(trackers, seqs, tmp_path / "serial", workers=0, factory=factory, progress=False)
    report = run_benchmark(trackers, seqs, tmp_path / "dask", workers=2, factory=factory, progress=False)
    assert len(report.done) == len(trackers) * len(seqs) and not report.failed
    for t in trackers:
        for s in seqs:
            a = np.loadtxt(tmp_path / "serial" / "results" / t / f"{s.name}.txt", delimiter=",")
            b = np.loadtxt(tmp_path / "dask" / "results" / t / f"{s.name}.txt", delimiter=",")
            assert np.array_equal(a, b), (t, s.name)
    one = evaluate(tmp_path / "serial" / "results", seqs)
    two = evaluate(tmp_path / "dask" / "results", seqs)
    assert [t.summary for t in one.trackers] == [t.summary for t in two.trackers]


def _rendered(rendered_sequences: Path, frames: int = 40) -> Sequence:
    """The turning boat of the rendered set, cut to ``frames`` frames."""
    seq = next(s for s in load_dataset(rendered_sequences, "got10k").sequences if "fast_manoeuvre" in s.name)
    return replace(seq, frames=seq.frames[:frames], gt=seq.gt[:frames],
                   visible=None if seq.visible is None else seq.visible[:frames])


def test_dask_two_workers_equal_one_process(tmp_path: Path, small_set: list[Sequence],
                                            rendered_sequences: Path) -> None:
    """OpenCV's KCF and the template tracker, on hand-made frames and 40 the simulator rendered."""
    _serial_and_dask(tmp_path, ["template", "kcf"], small_set[:2] + [_rendered(rendered_sequences)])


def test_dask_equal_with_a_deep_tracker(tmp_path: Path, rendered_sequences: Path) -> None:
    """NanoTrack (cv2.dnn) gives the same boxes on 2 Dask worker threads as in one process."""
    _serial_and_dask(tmp_path, ["nanotrack"], [_rendered(rendered_sequences)])


def test_existing_scheduler_address(tmp_path: Path, small_set: list[Sequence]) -> None:
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1", protocol="tcp://",
                      dashboard_address="127.0.0.1:0", silence_logs=40) as cluster:
        report = run_benchmark(["template"], small_set[:1], tmp_path, scheduler=cluster.scheduler_address,
                               factory=factory, progress=False)
    assert report.done == [("template", "seq0")]


def _parse(argv: list[str]) -> argparse.Namespace:
    top = argparse.ArgumentParser(prog="usvdash")
    top.add_argument("--config")
    sub = top.add_subparsers(dest="command")
    bench_cli.add_arguments(sub.add_parser("bench"))
    return top.parse_args(argv)


def test_cli_run_then_score(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = str(write_got10k(tmp_path / "data", [(160, 120)], frames=12))
    args = _parse(["bench", "--tracker", "kcf", "--tracker", "mil", "--dataset", data,
                   "--out", str(tmp_path / "run"), "--workers", "0", "--no-progress"])
    assert bench_cli.run(args) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert set(summary) == {"kcf", "mil"}
    assert set(summary["kcf"]) == {"auc", "op50", "op75", "precision", "norm_precision", "fps", "frames"}
    assert summary["kcf"]["frames"] == 12 and summary["kcf"]["fps"] > 0
    for name in ("report.md", "report.html", "success.png", "precision.png", "norm_precision.png", "speed.png"):
        assert (tmp_path / "run" / name).stat().st_size > 0
    assert "| kcf |" in (tmp_path / "run" / "report.md").read_text()

    args = _parse(["bench", "score", "--results", str(tmp_path / "run"), "--dataset", data,
                   "--out", str(tmp_path / "rescored"), "--got10k"])
    assert args.bench_command == "score" and bench_cli.run(args) == 0
    rescored = json.loads((tmp_path / "rescored" / "summary.json").read_text())
    assert rescored["kcf"]["auc"] == summary["kcf"]["auc"] and "ao" in rescored["kcf"]
    assert "| mil |" in capsys.readouterr().out

    with pytest.raises(ConfigError, match="--dataset PATH is needed"):
        bench_cli.run(_parse(["bench", "--tracker", "kcf", "--out", str(tmp_path)]))
    with pytest.raises(ConfigError, match="tracker 'kcf2' unknown; choose one of: .*csrt"):
        bench_cli.run(_parse(["bench", "--tracker", "kcf2", "--dataset", data, "--out", str(tmp_path)]))


def test_a_list_of_tracker_specs_keeps_each_specs_parameters() -> None:
    specs = split_tracker_specs("nanotrack@calibrated=false, vittrack,nanotrack@engine=onnxruntime,calibrated=false,"
                                "csrt")
    assert specs == ["nanotrack@calibrated=false", "vittrack", "nanotrack@engine=onnxruntime,calibrated=false", "csrt"]
    assert parse_tracker_spec(specs[2]) == ("nanotrack", {"engine": "onnxruntime", "calibrated": False})
