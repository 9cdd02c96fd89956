"""Data set readers: each layout written small on disk, detection, and errors that name file and line."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from usvdash.bench.datasets import detect_layout, load_dataset, polygons_to_boxes
from usvdash.errors import ConfigError, UnknownNameError


def _frames(folder: Path, n: int, pattern: str = "{:08d}.jpg") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    img = np.full((24, 32, 3), 80, np.uint8)
    for i in range(1, n + 1):
        cv2.imwrite(str(folder / pattern.format(i)), img)


def test_otb_with_comma_tab_and_space(tmp_path: Path) -> None:
    for name, sep in (("A", ","), ("B", "\t"), ("C", " ")):
        _frames(tmp_path / name / "img", 3, "{:04d}.jpg")
        rows = [sep.join(str(v) for v in (i, 2, 5, 6)) for i in range(3)]
        (tmp_path / name / "groundtruth_rect.txt").write_text("\n".join(rows) + "\n")
    ds = load_dataset(tmp_path)
    assert ds.layout == "otb" and [s.name for s in ds.sequences] == ["A", "B", "C"]
    for seq in ds.sequences:
        assert seq.gt.shape == (3, 4) and seq.gt[2].tolist() == [2, 2, 5, 6]
        assert [p.name for p in seq.frames] == ["0001.jpg", "0002.jpg", "0003.jpg"]
        assert seq.visible is None


def test_malformed_ground_truth_names_file_and_line(tmp_path: Path) -> None:
    _frames(tmp_path / "A" / "img", 3)
    (tmp_path / "A" / "groundtruth_rect.txt").write_text("1,2,3,4\n1,2,x,4\n1,2,3,4\n")
    with pytest.raises(ConfigError, match=r"groundtruth_rect\.txt:2: .*'1,2,x,4'"):
        load_dataset(tmp_path)
    (tmp_path / "A" / "groundtruth_rect.txt").write_text("1,2,3,4\n1,2,3,4\n1,2,3\n")
    with pytest.raises(ConfigError, match=r"groundtruth_rect\.txt:3: expected 4 values per line, got 3"):
        load_dataset(tmp_path)
    (tmp_path / "A" / "groundtruth_rect.txt").write_text("1,2,3,4\n" * 5)
    with pytest.raises(ConfigError, match="5 ground-truth rows but only 3 frames"):
        load_dataset(tmp_path)


def test_got10k_labels_and_synthetic_tags(tmp_path: Path) -> None:
    seq = tmp_path / "val" / "GOT-10k_Val_000001"
    _frames(seq, 4)
    (seq / "groundtruth.txt").write_text("1,1,5,5\n1,1,5,5\n0,0,0,0\n1,1,5,5\n")
    (seq / "absence.label").write_text("0\n0\n1\n0\n")
    (seq / "cover.label").write_text("8\n0\n0\n8\n")
    (seq / "meta_info.ini").write_text("[METAINFO]\nurl: x\nobject_class: ship\nresolution: (32, 24)\n")
    ds = load_dataset(tmp_path / "val")
    assert ds.layout == "got10k"
    s = ds.sequences[0]
    assert s.visible is not None and s.visible.tolist() == [True, False, False, True]
    assert s.resolution == (32, 24) and s.tags == {"object_class": "ship"}
    (seq / "meta_info.ini").write_text("[METAINFO]\nresolution: (32, 24)\nvisibility: fog\nsea_state: rough\n")
    ds = load_dataset(tmp_path / "val")
    assert ds.layout == "synthetic" and ds.sequences[0].tags == {"visibility": "fog", "sea_state": "rough"}
    (seq / "cover.label").write_text("8\n8\n")
    with pytest.raises(ConfigError, match=r"cover\.label: 2 labels but the ground truth has 4 frames"):
        load_dataset(tmp_path / "val")


def test_lasot_nested_by_class_with_visibility(tmp_path: Path) -> None:
    seq = tmp_path / "boat" / "boat-3"
    _frames(seq / "img", 4)
    (seq / "groundtruth.txt").write_text("1,1,5,5\n" * 4)
    (seq / "full_occlusion.txt").write_text("0,1,0,0")
    (seq / "out_of_view.txt").write_text("0,0,0,1")
    assert detect_layout(tmp_path) == "lasot"
    s = load_dataset(tmp_path).sequences[0]
    assert s.name == "boat-3" and s.tags == {"class": "boat"}
    assert s.visible is not None and s.visible.tolist() == [True, False, True, False]


def test_uav123_nan_rows_are_absent(tmp_path: Path) -> None:
    _frames(tmp_path / "data_seq" / "UAV123" / "boat9", 3, "{:06d}.jpg")
    (tmp_path / "anno" / "UAV123").mkdir(parents=True)
    (tmp_path / "anno" / "UAV123" / "boat9.txt").write_text("1,1,5,5\nNaN,NaN,NaN,NaN\n2,2,5,5\n")
    ds = load_dataset(tmp_path)
    assert ds.layout == "uav123"
    s = ds.sequences[0]
    assert s.visible is not None and s.visible.tolist() == [True, False, True] and s.gt[1].tolist() == [0, 0, 0, 0]


def test_vot_polygons_become_axis_aligned_boxes(tmp_path: Path) -> None:
    seq = tmp_path / "buoy"
    _frames(seq / "color", 2)
    (seq / "groundtruth.txt").write_text("10,0,20,10,10,20,0,10\n1,1,6,1,6,4,1,4\n")
    ds = load_dataset(tmp_path)
    assert ds.layout == "vot"
    assert ds.sequences[0].gt.tolist() == [[0, 0, 20, 20], [1, 1, 5, 3]]
    assert polygons_to_boxes(np.array([[1.0, 2, 3, 4]])).tolist() == [[1, 2, 3, 4]]


def test_unknown_layout_and_empty_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no known layout found"):
        load_dataset(tmp_path)
    _frames(tmp_path / "A" / "img", 1)
    (tmp_path / "A" / "groundtruth_rect.txt").write_text("1,1,1,1\n")
    with pytest.raises(UnknownNameError, match="choose one of: auto, got10k, lasot, otb"):
        load_dataset(tmp_path, layout="otb2015")
    with pytest.raises(ConfigError, match="is not a folder"):
        load_dataset(tmp_path / "nope")


def test_shared_real_sequences(sequences_dir: Path) -> None:
    ds = load_dataset(sequences_dir)
    lengths = {s.name: len(s) for s in ds.sequences}
    assert ds.layout == "otb" and lengths == {
        "Crossing": 120, "boat1": 301, "boat5": 169, "wakeboard4": 233, "wakeboard7": 67,
    }
    boat = next(s for s in ds.sequences if s.name == "boat1")
    assert boat.gt[0].tolist() == [393, 328, 155, 319]
    image = cv2.imread(str(boat.frames[0]))
    assert image is not None and image.shape == (720, 1280, 3)
