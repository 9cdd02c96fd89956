"""The sim, dataset synth and sheet commands, end to end through ``usvdash.cli.main``."""

from __future__ import annotations

import csv
import hashlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from got10k.datasets import GOT10k

from usvdash.cli import main


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_sim_writes_video_ground_truth_and_telemetry(tmp_path: Path) -> None:
    out = tmp_path / "run"
    rc = main(["sim", "--preset", "storm", "--scenario", "evasive", "--duration-s", "1", "--fps", "10",
               "--width", "320", "--height", "240", "--seed", "3", "--out", str(out)])
    assert rc == 0
    cap = cv2.VideoCapture(str(out / "video.mp4"))
    n, shape = 0, None
    while True:
        ok, img = cap.read()
        if not ok:
            break
        n, shape = n + 1, img.shape
    cap.release()
    assert n == 10 and shape == (240, 320, 3)
    gt = np.loadtxt(out / "groundtruth.txt", delimiter=",")
    assert gt.shape == (10, 4) and np.all(gt[:, 2:] > 0)
    with open(out / "telemetry.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10 and float(rows[-1]["t_s"]) == pytest.approx(0.9)
    assert float(rows[-1]["u_m_s"]) > 0.1  # the pursuit drives the boat
    assert {r["visibility"] for r in rows} <= {"visible", "partly_out_of_view", "out_of_view", "too_small"}


@pytest.mark.parametrize(("argv", "message"), [
    (["sim", "--scenario", "zigzag"],
     "scenario 'zigzag' unknown; choose one of: circle, crossing-port, crossing-starboard, evasive, gap, "
     "head-on, keep-in, line, overtaken, overtaking, pier, slalom, triangle, waypoints"),
    (["sim", "--sea", "choppy"],
     "sea 'choppy' unknown; choose one of: calm, fog, glare, moderate, rough, storm"),
    (["sim", "--sea", "storm", "--preset", "calm"], "--sea storm and --preset calm disagree"),
    (["sim", "--visibility", "smog"], "visibility 'smog' unknown; choose one of: clear, dust, fog, haze"),
    (["sim", "--preset", "hurricane"], "preset 'hurricane' unknown; choose one of: calm, fog, glare, moderate"),
    (["sim", "--duration-s", "-3"], "--duration-s must be a number of seconds > 0, got -3.0"),
    (["sim", "--width", "99999"], "--width must be in 64..1920 px, got 99999"),
    (["sim", "--height", "10"], "--height must be in 48..1080 px, got 10"),
    (["dataset", "synth", "--frames", "0"], "--frames must be in 1..100000, got 0"),
    (["dataset", "synth", "--width", "5000"], "--width must be in 64..1920 px, got 5000"),
    (["sheet", "--out", "x.jpg"], "--out must name a .png file"),
])
def test_bad_input_gets_a_clear_error(
        argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--out", str(tmp_path / "o")] if "--out" not in argv else argv) == 2
    err = capsys.readouterr().err
    assert message in err, err


def test_dataset_synth_is_got10k_and_byte_identical_per_seed(tmp_path: Path) -> None:
    args = ["dataset", "synth", "--sequences", "8", "--frames", "3", "--width", "160", "--height", "120"]
    a, b, c = tmp_path / "a" / "train", tmp_path / "b" / "train", tmp_path / "c" / "train"
    assert main([*args, "--seed", "5", "--out", str(a)]) == 0
    assert main([*args, "--seed", "5", "--out", str(b)]) == 0
    assert main([*args, "--seed", "6", "--out", str(c)]) == 0
    assert _digest(a) == _digest(b)
    assert _digest(a) != _digest(c)
    names = (a / "list.txt").read_text().split()
    assert [n.split("_", 2)[2] for n in names] == ["calm", "moderate", "storm_dust", "fog", "glare",
                                                  "distractors", "fast_manoeuvre", "scale_change"]
    data = GOT10k(str(tmp_path / "a"), subset="train", return_meta=True)
    assert len(data) == 8
    for i in range(8):
        files, anno, meta = data[i]
        assert len(files) == 3 and anno.shape == (3, 4)
        assert meta["conditions"] == names[i].split("_", 2)[2]
        assert meta["cover"].shape == (3,) and set(meta["absence"]) <= {0.0, 1.0}
        image = cv2.imread(files[0])
        assert image is not None and image.shape == (120, 160, 3)
    storm = (a / names[2] / "meta_info.ini").read_text()
    assert "visibility: dust" in storm and "visibility_m: 200" in storm


def test_cover_levels_follow_got10k_bins() -> None:
    from usvdash.sim.dataset import cover_level

    assert [cover_level(f) for f in (0.0, 0.1, 0.15, 0.16, 0.5, 0.89, 0.95, 1.0)] == [0, 1, 1, 2, 4, 6, 7, 8]


def test_sheet_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "img" / "sheet.png"
    assert main(["sheet", "--out", str(out), "--at-s", "0.5", "--columns", "4"]) == 0
    img = cv2.imread(str(out))
    assert img is not None and img.shape == (600, 1600, 3)
    tiles = [img[r * 300 + 30 : (r + 1) * 300, c * 400 : (c + 1) * 400] for r in range(2) for c in range(4)]
    means = [t.reshape(-1, 3).mean(axis=0) for t in tiles]
    assert np.linalg.norm(means[2] - means[0]) > 15  # the dust tile does not look like the calm one
