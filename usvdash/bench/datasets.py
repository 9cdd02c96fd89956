"""Readers for the tracking data set layouts people have, with the layout detected on disk.

Every reader returns the same thing: a list of :class:`Sequence` (frame paths, ``x, y, w, h``
ground truth in pixels, an optional visibility mask, condition tags). Absent targets become
rows of zeros with ``visible = False``, so the metrics never see NaN ground truth.

Layouts (one registry, name -> reader):
  otb       ``<seq>/groundtruth_rect.txt`` (comma, tab or space) + ``<seq>/img/*.jpg``
  got10k    ``<seq>/groundtruth.txt`` + ``absence.label`` / ``cover.label`` / ``meta_info.ini``
  synthetic our generated set: the GOT-10k layout, condition tags in ``meta_info.ini``
  lasot     ``[<class>/]<seq>/groundtruth.txt`` + ``full_occlusion.txt`` + ``out_of_view.txt`` + ``img/``
  uav123    ``anno/<subset>/<seq>.txt`` + ``data_seq/<subset>/<folder>/*.jpg`` (NaN rows = absent)
  vot       ``<seq>/groundtruth.txt`` with 8-value polygons (or 4-value boxes) + ``color/`` or frames
"""

from __future__ import annotations

import configparser
import json
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usvdash.errors import ConfigError, check_choice

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
_SPLIT = re.compile(r"[,\t ]+")
# meta_info.ini keys of GOT-10k itself; any other key is a condition tag of our synthetic set.
GOT10K_META_KEYS = frozenset(
    {"url", "begin_time", "end_time", "anno_fps", "object_class", "motion_class", "major_class",
     "root_class", "motion_adverb", "resolution"}
)
# Keys that describe a sequence but are not conditions to break results down by.
NON_CONDITION_KEYS = frozenset({"url", "begin_time", "end_time", "begin", "end", "anno_fps", "resolution",
                                "seed", "frames", "frame_count", "fps", "generator", "version",
                                "visibility_m"})
# OTB sequences whose ground truth starts after the first image (OTB's own notes).
_OTB_START_FRAME = {"david": 300}


@dataclass(frozen=True, eq=False)
class Sequence:
    """One annotated sequence.

    ``gt`` is ``(N, 4)`` float64 ``x, y, w, h`` (top-left, pixels); ``visible`` is ``(N,)`` bool
    or None when the layout has no visibility labels; ``tags`` are condition tags
    (``{"visibility": "fog"}``); ``resolution`` is ``(width_px, height_px)`` when the layout says.
    """

    name: str
    frames: tuple[Path, ...]
    gt: np.ndarray
    visible: np.ndarray | None = None
    tags: dict[str, str] = field(default_factory=dict)
    layout: str = ""
    resolution: tuple[int, int] | None = None

    def __len__(self) -> int:
        return len(self.gt)


@dataclass(frozen=True, eq=False)
class Dataset:
    """A named list of sequences read from ``root`` in one layout."""

    name: str
    root: Path
    layout: str
    sequences: tuple[Sequence, ...]

    @property
    def frames(self) -> int:
        return sum(len(s) for s in self.sequences)


# ---------------------------------------------------------------- text parsing
def read_boxes(path: Path, columns: tuple[int, ...] = (4,), allow_nan: bool = False) -> np.ndarray:
    """Rows of numbers separated by comma, tab or space; errors name the file and the line."""
    rows: list[list[float]] = []
    width: int | None = None
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        text = line.strip()
        if not text:
            continue
        parts = [p for p in _SPLIT.split(text) if p]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(
                f"{path}:{lineno}: ground truth must be numbers separated by comma, tab or space, "
                f"got {text!r}") from None
        if len(values) not in columns:
            want = " or ".join(str(c) for c in columns)
            raise ConfigError(f"{path}:{lineno}: expected {want} values per line, got {len(values)}: "
                              f"{text!r}")
        if width is not None and len(values) != width:
            raise ConfigError(f"{path}:{lineno}: {len(values)} values, but earlier lines have {width}")
        width = len(values)
        if not allow_nan and not all(np.isfinite(values)):
            raise ConfigError(f"{path}:{lineno}: NaN or infinite value in ground truth: {text!r}")
        rows.append(values)
    if not rows:
        raise ConfigError(f"{path}: ground truth file is empty")
    return np.asarray(rows, dtype=np.float64)


def read_flags(path: Path, length: int) -> np.ndarray:
    """Integer labels, one per frame, on lines or comma-separated (LaSOT); checked against ``length``."""
    text = path.read_text().replace(",", " ").split()
    try:
        values = np.asarray([int(float(t)) for t in text], dtype=np.int64)
    except ValueError:
        bad = next(t for t in text if not _is_number(t))
        raise ConfigError(f"{path}: labels must be integers, got {bad!r}") from None
    if len(values) != length:
        raise ConfigError(f"{path}: {len(values)} labels but the ground truth has {length} frames")
    return values


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def polygons_to_boxes(values: np.ndarray) -> np.ndarray:
    """VOT 8-value polygons -> axis-aligned ``x, y, w, h`` (min/max of the corners, as pytracking)."""
    if values.shape[1] == 4:
        return values
    xs, ys = values[:, 0::2], values[:, 1::2]
    x0, y0 = xs.min(axis=1), ys.min(axis=1)
    return np.stack([x0, y0, xs.max(axis=1) - x0, ys.max(axis=1) - y0], axis=1)


def list_images(folder: Path) -> tuple[Path, ...]:
    return tuple(sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES))


def _match_frames(seq_dir: Path, gt_file: Path, frames: tuple[Path, ...], n_gt: int,
                  start: int = 0) -> tuple[Path, ...]:
    if not frames:
        raise ConfigError(f"{seq_dir}: no image frames ({', '.join(IMAGE_SUFFIXES)}) found")
    frames = frames[start:]
    if len(frames) < n_gt:
        raise ConfigError(f"{gt_file}: {n_gt} ground-truth rows but only {len(frames)} frames in "
                          f"{frames[0].parent}")
    return frames[:n_gt]


# ---------------------------------------------------------------- one reader per layout
def _read_otb(root: Path) -> list[Sequence]:
    out = []
    for seq_dir in _sequence_dirs(root, lambda d: any(d.glob("groundtruth_rect*.txt"))):
        gt_files = sorted(f for f in seq_dir.glob("groundtruth_rect*.txt") if f.read_text().strip())
        images = list_images(seq_dir / "img")
        for i, gt_file in enumerate(gt_files, start=1):
            gt = read_boxes(gt_file)
            start = _OTB_START_FRAME.get(seq_dir.name.lower(), 1) - 1
            name = seq_dir.name if len(gt_files) == 1 else f"{seq_dir.name}.{i}"
            frames = _match_frames(seq_dir, gt_file, images, len(gt), start)
            out.append(Sequence(name, frames, gt, None, {}, "otb"))
    return out


def _read_meta(path: Path) -> dict[str, str]:
    if not path.is_file():
        return {}
    parser = configparser.ConfigParser(interpolation=None)
    text = path.read_text()
    try:
        parser.read_string(text if text.lstrip().startswith("[") else "[METAINFO]\n" + text)
    except configparser.Error as exc:
        raise ConfigError(f"{path}: not a valid meta_info.ini ({exc})") from None
    return {k: v.strip() for section in parser.sections() for k, v in parser[section].items()}


def _parse_resolution(meta: dict[str, str]) -> tuple[int, int] | None:
    nums = re.findall(r"\d+", meta.get("resolution", ""))
    return (int(nums[0]), int(nums[1])) if len(nums) >= 2 else None


def _read_got10k(root: Path, layout: str = "got10k") -> list[Sequence]:
    out = []
    for seq_dir in _sequence_dirs(root, _is_got10k_dir):
        gt_file = seq_dir / "groundtruth.txt"
        gt = read_boxes(gt_file)
        frames = _match_frames(seq_dir, gt_file, list_images(seq_dir), len(gt))
        visible = np.ones(len(gt), dtype=bool)
        if (seq_dir / "absence.label").is_file():
            visible &= read_flags(seq_dir / "absence.label", len(gt)) == 0
        if (seq_dir / "cover.label").is_file():
            visible &= read_flags(seq_dir / "cover.label", len(gt)) > 0
        meta = _read_meta(seq_dir / "meta_info.ini")
        tags = {k: v for k, v in meta.items() if k not in NON_CONDITION_KEYS}
        kind = "synthetic" if set(meta) - GOT10K_META_KEYS else layout
        out.append(Sequence(seq_dir.name, frames, gt, visible, tags, kind, _parse_resolution(meta)))
    return out


def _read_lasot(root: Path) -> list[Sequence]:
    out = []
    for seq_dir in _sequence_dirs(root, _is_lasot_dir, depth=2):
        gt_file = seq_dir / "groundtruth.txt"
        gt = read_boxes(gt_file)
        frames = _match_frames(seq_dir, gt_file, list_images(seq_dir / "img"), len(gt))
        occluded = read_flags(seq_dir / "full_occlusion.txt", len(gt)) > 0
        out_of_view = read_flags(seq_dir / "out_of_view.txt", len(gt)) > 0
        tags = {"class": seq_dir.parent.name} if seq_dir.parent != root else {}
        out.append(Sequence(seq_dir.name, frames, gt, ~(occluded | out_of_view), tags, "lasot"))
    return out


def _uav123_ranges() -> dict[str, dict[str, object]]:
    """UAV123's sub-sequence frame ranges (``bird1_1`` = frames 1-253 of ``bird1``), from got10k."""
    try:
        import got10k.datasets
    except ImportError:
        return {}
    path = Path(got10k.datasets.__file__).parent / "uav123.json"
    data = json.loads(path.read_text()) if path.is_file() else {}
    return {name: spec for subset in data.values() for name, spec in subset.items()}


def _read_uav123(root: Path) -> list[Sequence]:
    anno_dir, data_dir = root / "anno", root / "data_seq"
    subsets = [d.name for d in sorted(anno_dir.iterdir()) if d.is_dir()]
    subset = "UAV123" if "UAV123" in subsets else (subsets[0] if subsets else "")
    if subset:
        anno_dir = anno_dir / subset
        data_dir = data_dir / subset if (data_dir / subset).is_dir() else data_dir
    ranges = None
    out = []
    for gt_file in sorted(anno_dir.glob("*.txt")):
        name = gt_file.stem
        gt = read_boxes(gt_file, allow_nan=True)
        absent = ~np.isfinite(gt).all(axis=1)
        gt[absent] = 0.0
        folder, start = data_dir / name, 0
        if not folder.is_dir():
            ranges = _uav123_ranges() if ranges is None else ranges
            spec = ranges.get(name)
            if spec is None:
                raise ConfigError(f"{gt_file}: no frame folder {folder} and no known frame range for "
                                  f"'{name}'")
            folder, start = data_dir / str(spec["folder_name"]), int(spec["start_frame"]) - 1  # type: ignore[call-overload]
        frames = _match_frames(folder, gt_file, list_images(folder), len(gt), start)
        out.append(Sequence(name, frames, gt, ~absent, {}, "uav123"))
    if not out:
        raise ConfigError(f"{anno_dir}: no annotation files (*.txt) for UAV123")
    return out


def _read_vot(root: Path) -> list[Sequence]:
    out = []
    for seq_dir in _sequence_dirs(root, lambda d: (d / "groundtruth.txt").is_file()):
        gt_file = seq_dir / "groundtruth.txt"
        gt = polygons_to_boxes(read_boxes(gt_file, columns=(4, 8), allow_nan=True))
        absent = ~np.isfinite(gt).all(axis=1)
        gt[absent] = 0.0
        image_dir = seq_dir / "color" if (seq_dir / "color").is_dir() else seq_dir
        frames = _match_frames(seq_dir, gt_file, list_images(image_dir), len(gt))
        out.append(Sequence(seq_dir.name, frames, gt, ~absent, {}, "vot"))
    return out


READERS: dict[str, Callable[[Path], list[Sequence]]] = {
    "otb": _read_otb,
    "got10k": _read_got10k,
    "synthetic": lambda root: _read_got10k(root, "synthetic"),
    "lasot": _read_lasot,
    "uav123": _read_uav123,
    "vot": _read_vot,
}


# ---------------------------------------------------------------- detection
def _is_got10k_dir(d: Path) -> bool:
    return (d / "groundtruth.txt").is_file() and any(
        (d / f).is_file() for f in ("absence.label", "cover.label", "meta_info.ini"))


def _is_lasot_dir(d: Path) -> bool:
    return (d / "groundtruth.txt").is_file() and (d / "full_occlusion.txt").is_file()


def _classify(d: Path) -> str | None:
    if any(d.glob("groundtruth_rect*.txt")):
        return "otb"
    if _is_lasot_dir(d):
        return "lasot"
    if _is_got10k_dir(d):
        return "got10k"
    if (d / "groundtruth.txt").is_file():
        return "vot"
    return None


def _sequence_dirs(root: Path, is_seq: Callable[[Path], bool], depth: int = 1) -> list[Path]:
    """``root`` itself when it is one sequence, else matching folders up to ``depth`` levels down."""
    if is_seq(root):
        return [root]
    found: list[Path] = []
    level = [root]
    for _ in range(depth):
        children = [c for d in level for c in sorted(d.iterdir()) if c.is_dir()]
        found += [c for c in children if is_seq(c)]
        level = [c for c in children if not is_seq(c)]
    return found


def detect_layout(root: Path) -> str:
    """The layout of ``root``; raises ConfigError saying what was looked for."""
    if (root / "anno").is_dir() and (root / "data_seq").is_dir():
        return "uav123"
    kinds = {k for k in [_classify(root)] if k}
    if not kinds:
        children = [c for c in sorted(root.iterdir()) if c.is_dir()]
        kinds = {k for c in children if (k := _classify(c))}
        if not kinds:  # LaSOT nests sequences under class folders
            kinds = {k for c in children for g in sorted(c.iterdir()) if g.is_dir() and (k := _classify(g))}
    if not kinds:
        raise ConfigError(
            f"dataset '{root}': no known layout found (looked for groundtruth_rect.txt (OTB), "
            "groundtruth.txt (+ absence.label/cover.label/meta_info.ini: GOT-10k; "
            "+ full_occlusion.txt: LaSOT; else VOT), anno/ + data_seq/ (UAV123))")
    if len(kinds) > 1:
        raise ConfigError(f"dataset '{root}': mixed layouts {sorted(kinds)}; point at one layout")
    return kinds.pop()


def load_dataset(path: str | Path, layout: str = "auto") -> Dataset:
    """Read every sequence under ``path``.

    Args:
        path: data set root, or one sequence folder.
        layout: ``auto`` (detected) or one of ``READERS``.

    Returns:
        A :class:`Dataset` whose layout is ``synthetic`` when GOT-10k-style folders carry our tags.
    """
    root = Path(path)
    if not root.is_dir():
        raise ConfigError(f"--dataset '{root}' is not a folder")
    if layout == "auto":
        layout = detect_layout(root)
    check_choice("dataset layout", layout, ["auto", *READERS])
    sequences = READERS[layout](root)
    if not sequences:
        raise ConfigError(f"dataset '{root}': no {layout} sequences found")
    names = [s.name for s in sequences]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(f"dataset '{root}': sequence names repeat: {', '.join(dup)}")
    if layout == "got10k" and any(s.layout == "synthetic" for s in sequences):
        layout = "synthetic"
    return Dataset(root.name, root, layout, tuple(sequences))
