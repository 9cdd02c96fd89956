"""Shared test set-up: model files come from the package (or $USVDASH_MODEL_DIR), never from the internet."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED = REPO_ROOT.parent / "shared"
SEQUENCES_ENV = "USVDASH_SEQUENCES_DIR"
SEQUENCES = SHARED / "data" / "sequences"
"""Where the real sequences are looked for when ``USVDASH_SEQUENCES_DIR`` is not set."""
REAL_SEQUENCES = ("boat1", "boat5", "wakeboard4", "wakeboard7", "Crossing")
"""The real clips the ``real_sequences`` tests read, in the OTB layout (UAV123: boat1, boat5,
wakeboard4, wakeboard7; OTB-2015: Crossing). They carry no licence to ship, so they stay outside."""
RENDERED = (("calm", 0), ("moderate", 2), ("scale_change", 1), ("fast_manoeuvre", 4))
"""(condition of usvdash.sim.dataset, index into TARGET_LOOKS): clear air and a boat in full view,
a still, a steady, a shrinking and a turning one, each in other colours."""
REQUIRE_SHARED_ENV = "USVDASH_REQUIRE_SHARED"
"""Set (CI's shared step does): a test whose shared files are missing fails instead of skipping."""
RENDERED_FRAMES = 60
RENDERED_SEED = 0

# The user's own cache is never read: a test run sees what a fresh install has (the packaged models).
os.environ["XDG_CACHE_HOME"] = _EMPTY_CACHE = tempfile.mkdtemp(prefix="usvdash-test-cache-")
atexit.register(shutil.rmtree, _EMPTY_CACHE, ignore_errors=True)
# Tests record only where they ask to (into a temporary folder), never into the working directory.
os.environ.setdefault("USVDASH_RECORDING__ENABLED", "false")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test that reads the real sequences is marked, so ``-m real_sequences`` runs just those."""
    for item in items:
        if "sequences_dir" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.real_sequences)


@pytest.fixture(scope="session")
def sequences_dir() -> Path:
    """The real OTB-layout sequences: ``$USVDASH_SEQUENCES_DIR``, else ``../shared/data/sequences``."""
    root = Path(os.environ.get(SEQUENCES_ENV) or SEQUENCES).expanduser()
    missing = [n for n in REAL_SEQUENCES if not (root / n / "groundtruth_rect.txt").is_file()]
    if missing:
        where = f"{root} lacks {', '.join(missing)}" if root.is_dir() else f"no folder {root}"
        reason = (f"real sequences not found ({where}): set {SEQUENCES_ENV} to a folder with "
                  f"{', '.join(REAL_SEQUENCES)} in the OTB layout (UAV123 / OTB-2015), then run `make test-shared`")
        if os.environ.get(REQUIRE_SHARED_ENV):  # CI's shared step: a wrong path must not pass as skips
            pytest.fail(reason)
        pytest.skip(reason)
    return root


@pytest.fixture(scope="session")
def rendered_sequences(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Sequences the simulator renders once per session (GOT-10k layout, ~2 s, same seed same bytes),
    so tests that need frames of a boat but not real water run on a fresh clone.

    Read them with ``usvdash.bench.datasets.load_dataset(path, "got10k")``: 640 x 480 px, 30 fps,
    ``RENDERED_FRAMES`` frames each, the target visible in every frame.
    """
    from usvdash.config import SimSettings
    from usvdash.sim.dataset import CONDITIONS, TARGET_LOOKS, write_sequence

    root = tmp_path_factory.mktemp("rendered_sequences")
    names = []
    for i, (condition, look) in enumerate(RENDERED):
        settings, chase = CONDITIONS[condition](SimSettings())
        hull, cabin = TARGET_LOOKS[look]
        settings = settings.model_copy(update={"target": settings.target.model_copy(
            update={"hull_bgr": hull, "cabin_bgr": cabin})})
        names.append(f"usvsim_{i + 1:04d}_{condition}")
        write_sequence(root / names[-1], settings, RENDERED_SEED * 10007 + i, RENDERED_FRAMES, chase, [condition])
    (root / "list.txt").write_text("\n".join(names) + "\n")
    return root
