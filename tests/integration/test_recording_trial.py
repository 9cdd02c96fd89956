"""Every trial run is recorded: boxes, navigation, setpoints and thrust; its frames with --record."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

from usvdash.cli import main


def _topics(folder: Path) -> Counter[str]:
    files = sorted(folder.glob("*.mcap"))
    assert len(files) == 1, files
    counts: Counter[str] = Counter()
    with files[0].open("rb") as f:
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] += 1
    return counts


@pytest.mark.parametrize("record_frames", [False, True])
def test_a_trial_run_writes_an_mcap_with_or_without_its_frames(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, record_frames: bool
) -> None:
    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")  # tests/conftest.py switches it off
    args = ["trial", "--scenario", "line", "--sea", "calm", "--controller", "pid", "--tracker", "oracle",
            "--seeds", "1", "--duration-s", "2", "--workers", "1", "--out", str(tmp_path)]
    assert main(args + (["--record"] if record_frames else [])) == 0
    counts = _topics(tmp_path / "recordings")
    assert counts["/usvdash/thrust"] == 100 and counts["/usvdash/nav"] == 100  # 2 s at 50 Hz
    assert counts["/usvdash/frame"] == 60  # 2 s at 30 fps
    assert counts["/camera/image"] == (60 if record_frames else 0), counts
    # every sweep once: the 30 Hz LiDAR is read at the 50 Hz control periods, so a new sweep comes
    # every second period (25 Hz)
    assert counts["/lidar/scan"] == 50, counts


def test_a_replayed_recording_gives_the_recorded_lidar_sweeps_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import math

    import numpy as np

    from usvdash.recording.reader import open_recording
    from usvdash.recording.replay import RecordingNav

    monkeypatch.setenv("USVDASH_RECORDING__ENABLED", "true")
    args = ["trial", "--scenario", "gap", "--sea", "calm", "--controller", "pid", "--tracker", "oracle",
            "--seeds", "1", "--duration-s", "2", "--workers", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    path = sorted((tmp_path / "recordings").glob("*.mcap"))[0]
    recording = open_recording(path)
    sweeps = recording.series["/lidar/scan"]
    t_rec, msg = sweeps[len(sweeps) // 2]
    nav = RecordingNav(recording).read(t_rec)
    assert nav.scan is not None
    recorded = np.asarray(msg["ranges"])
    hit = np.asarray(msg["intensities"]) > 0
    assert hit.sum() > 10  # the target and the gap's boats are within reach
    assert nav.scan.n_beams == recorded.size
    np.testing.assert_allclose(nav.scan.ranges_m[hit], recorded[hit], atol=1e-3)
    assert np.isnan(nav.scan.ranges_m[~hit]).all()
    assert math.isclose(float(nav.scan.angles_rad()[-1]), msg["end_angle"], abs_tol=1e-6)
    assert math.isclose(nav.scan.t_s, t_rec, abs_tol=1e-9)
