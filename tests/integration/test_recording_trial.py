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
