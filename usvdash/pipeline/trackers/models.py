"""Model files of the deep trackers: where they come from, their sha256, their licence, the cache.

A file is looked for, in this order, in ``$USVDASH_MODEL_DIR`` (when set), the user cache
``$XDG_CACHE_HOME/usvdash/models`` (``~/.cache/usvdash/models``), and the files shipped inside the
package (``usvdash/models``: every file of ``MODEL_FILES``); the first copy found decides (it must
match its sha256, else it is reported as corrupt). Downloads are for updates and slimmed installs.
``usvdash serve``, ``make serve`` and the tests all use this order. Files are fetched only by
``usvdash models fetch`` into the first writable folder of the two (urllib, written to a ``.part``
file, renamed after the sha256 matches); nothing here downloads on its own.
"""

from __future__ import annotations

import hashlib
import os
import urllib.request
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from usvdash.errors import ModelFileCorrupt, ModelFileMissing, check_choice
from usvdash.models import PACKAGED_DIR

FETCH_HINT = "run: usvdash models fetch"
_SIAMTRACKERS = "https://raw.githubusercontent.com/HonglinChu/SiamTrackers/master/NanoTrack/models"
_OPENCV_ZOO_LFS = "https://media.githubusercontent.com/media/opencv/opencv_zoo/main/models"
_LIGHTFC = "https://raw.githubusercontent.com/EDOGing/LightFC_Deploy/f57c00f8/LightFC_web"
PACKAGE_URL = "package://usvdash/models"
"""The "address" of files made here that ship only inside the package."""


@dataclass(frozen=True)
class ModelFile:
    """One model file: cached under ``name``, fetched from ``url``; any of ``sha256`` is accepted.

    ``url`` is ``package://usvdash/models/NAME`` for a file made here that ships only inside the
    package (nothing to fetch)."""

    name: str
    description: str
    url: str
    sha256: tuple[str, ...]
    size_bytes: int
    licence: str


MODEL_FILES: dict[str, ModelFile] = {
    m.name: m
    for m in (
        ModelFile(
            "nanotrack_v2_backbone.onnx", "NanoTrack v2 backbone (cv2.TrackerNano)",
            f"{_SIAMTRACKERS}/nanotrackv2/nanotrack_backbone_sim.onnx",
            ("530bdd0cd00f19afab79a863e71ba71e3312395a5dc9151af675082bdaaa2fc4",), 1056849, "Apache-2.0",
        ),
        ModelFile(
            "nanotrack_v2_head.onnx", "NanoTrack v2 neck+head (cv2.TrackerNano)",
            f"{_SIAMTRACKERS}/nanotrackv2/nanotrack_head_sim.onnx",
            ("0d8c0637be849f092cc7236cae02e55c8b9455ebe37ba50601d6115db4247cd9",), 726198, "Apache-2.0",
        ),
        ModelFile(
            # Made here (usvdash train nanotrack): v2's graph, weights fine-tuned on maritime pairs;
            # Apache-2.0 as its origin, model card nanotrack_sea_backbone.json beside it.
            "nanotrack_sea_backbone.onnx", "NanoTrack v2 backbone fine-tuned for the sea (nanotrack-sea)",
            f"{PACKAGE_URL}/nanotrack_sea_backbone.onnx",
            ("a656586c7d6bdcab5a8eaf1b2b6989ddf40b40cea7540967c3b8d28ea4991b21",), 1056858, "Apache-2.0",
        ),
        ModelFile(
            "nanotrack_sea_head.onnx", "NanoTrack v2 neck+head fine-tuned for the sea (nanotrack-sea)",
            f"{PACKAGE_URL}/nanotrack_sea_head.onnx",
            ("6ee43e3cbd5c896131ac71662aa80095d93467d8b63a9050f026d0f0e9a10a56",), 726207, "Apache-2.0",
        ),
        ModelFile(
            "nanotrack_v3_backbone.onnx", "NanoTrack v3 backbone, 96 channels (nanotrack3)",
            f"{_SIAMTRACKERS}/nanotrackv3/nanotrack_backbone.onnx",
            ("50be1320abf9384fd3479ea829f95e244cf3f3838190c5ab60c750fb8c1ce828",), 1431635, "Apache-2.0",
        ),
        ModelFile(
            "nanotrack_v3_head.onnx", "NanoTrack v3 head, 15x15 maps (nanotrack3)",
            f"{_SIAMTRACKERS}/nanotrackv3/nanotrack_head.onnx",
            ("75357903be3f4817c965af16cb5a11fd32b1467f597a408405a98635ac63f61d",), 1183740, "Apache-2.0",
        ),
        ModelFile(
            # The released opencv_zoo file (Git LFS); the shared copy is the same model before
            # onnx-simplification. Both load in cv2.TrackerVit, so both hashes are accepted.
            "vittrack.onnx", "VitTrack (cv2.TrackerVit, OpenCV GSoC 2023)",
            f"{_OPENCV_ZOO_LFS}/object_tracking_vittrack/object_tracking_vittrack_2023sep.onnx",
            (
                "2990f0b7cd44d92afa48cd97db6de7be113fc1d9594fddb74e2725c10478e91d",
                "ac1418b43519a5118dba03e1db181b5ca83f3a61b76582841ce8a725d8bfa249",
            ),
            714726, "Apache-2.0",
        ),
        ModelFile(
            "lightfc_backbone_fp32.onnx", "LightFC template branch, fp32 (lightfc)",
            f"{_LIGHTFC}/lightfc_ep0400_backbone.onnx",
            ("a4b1b0c25f089338e25c3a826160d7c3573c18b75078681c70947c00705ec2f0",), 2171782, "MIT",
        ),
        ModelFile(
            "lightfc_backbone_w8a8.onnx", "LightFC template branch, W8A8-quantised",
            f"{_LIGHTFC}/quantized/lightfc_w8a8_backbone_opset12.onnx",
            ("cffb8ff5c7d1e3cbbb8e3ea220faaa5b58fc68b3d666d4ea1582921e28b835ab",), 700149, "MIT",
        ),
        ModelFile(
            "lightfc_tracking_w8a8.onnx", "LightFC search branch + fusion + head, W8A8-quantised (lightfc)",
            f"{_LIGHTFC}/quantized/lightfc_w8a8_tracking_opset12.onnx",
            ("52eb198f1bed52644bb6efda8396a646bfcc321ccfa86e949e50f0317e9e209c",), 3396344, "MIT",
        ),
        ModelFile(
            # Trained here (usvdash train siamfc, docs/learning.md) and shipped in the package; its
            # model card siamfc.json lies beside it. Nothing to fetch: the URL names the package copy.
            "siamfc.onnx", "SiamFC embedding, width 0.5, trained on synthetic sea sequences (siamfc)",
            "package://usvdash/models/siamfc.onnx",
            ("d7f69e72b2b152d8af186955d69882f91a5b12c2a0f09f343ee44def9e6332d9",), 2373001, "Apache-2.0",
        ),
    )
}

_verified: dict[tuple[str, int, int], bool] = {}  # (path, size, mtime_ns) -> sha256 matched


def model_dir() -> Path:
    """The folder ``usvdash models fetch`` writes to (not created here)."""
    env = os.environ.get("USVDASH_MODEL_DIR")
    if env:
        return Path(env).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "usvdash" / "models"


def search_dirs() -> list[Path]:
    """Where model files are looked for, first match wins: $USVDASH_MODEL_DIR, user cache, package."""
    dirs = [model_dir()]
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    dirs.append(Path(cache) / "usvdash" / "models")
    dirs.append(PACKAGED_DIR)
    return list(dict.fromkeys(dirs))


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _verified_ok(path: Path, spec: ModelFile) -> bool:
    st = path.stat()
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _verified:
        _verified[key] = sha256_of(path) in spec.sha256
    return _verified[key]


def locate(name: str) -> tuple[Path | None, str | None]:
    """(path, None) for the first copy of ``name`` in ``search_dirs()`` when its sha256 matches, else
    (None, the reason with the fix). The first copy found decides: a corrupt file is reported, not
    skipped, so a bad download in your own folder does not hide behind the packaged copy."""
    spec = MODEL_FILES[check_choice("model file", name, MODEL_FILES)]
    for folder in search_dirs():
        path = folder / name
        if path.is_file():
            if _verified_ok(path, spec):
                return path, None
            return None, (f"model file {path} is corrupt (sha256 mismatch); "
                          f"run: usvdash models fetch --force {name}")
    where = ", ".join(str(d) for d in search_dirs())
    return None, f"model file {name} missing (looked in {where}); {FETCH_HINT}"


def status(name: str) -> str | None:
    """None when a copy whose sha256 matches is found, else the reason with the fix."""
    return locate(name)[1]


def missing_reason(names: Iterable[str]) -> str | None:
    """The first problem among ``names`` (see ``status``), or None when all are ready."""
    for name in names:
        reason = status(name)
        if reason:
            return reason
    return None


def model_path(name: str) -> Path:
    """Path of a verified model file; raises ModelFileMissing / ModelFileCorrupt with the fix."""
    path, reason = locate(name)
    if path is not None:
        return path
    assert reason is not None
    if "corrupt" in reason:
        raise ModelFileCorrupt(reason)
    raise ModelFileMissing(reason)


def fetch(
    name: str, *, force: bool = False, progress: Callable[[int, int], None] | None = None,
    timeout_s: float = 60.0,
) -> Path:
    """Download ``name`` into the cache unless a good copy is there; check its sha256 first.

    Args:
        progress: called with (bytes so far, total bytes) while downloading.
    Returns:
        The path of the verified file (a copy found in ``search_dirs()`` unless ``force``).
        Raises ModelFileCorrupt when the download's hash is wrong.
    """
    spec = MODEL_FILES[check_choice("model file", name, MODEL_FILES)]
    found, _ = locate(name)
    if not force and found is not None:
        return found
    if spec.url.startswith("package://"):
        raise ModelFileMissing(f"model file {name} ships inside the usvdash package and has no download "
                               f"address; reinstall usvdash to restore it")
    path = model_dir() / name
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")
    digest = hashlib.sha256()
    with urllib.request.urlopen(spec.url, timeout=timeout_s) as resp, part.open("wb") as out:
        total = int(resp.headers.get("Content-Length") or spec.size_bytes)
        done = 0
        for chunk in iter(lambda: resp.read(1 << 16), b""):
            out.write(chunk)
            digest.update(chunk)
            done += len(chunk)
            if progress:
                progress(done, total)
    if digest.hexdigest() not in spec.sha256:
        part.unlink(missing_ok=True)
        raise ModelFileCorrupt(
            f"download of {name} from {spec.url} has sha256 {digest.hexdigest()}, "
            f"expected {' or '.join(spec.sha256)}; nothing was written"
        )
    part.replace(path)
    return path
