"""Shared test set-up: model files come from ../shared/models, never from the internet."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED = REPO_ROOT.parent / "shared"
SEQUENCES = SHARED / "data" / "sequences"

os.environ.setdefault("USVDASH_MODEL_DIR", str(SHARED / "models"))
# Tests record only where they ask to (into a temporary folder), never into the working directory.
os.environ.setdefault("USVDASH_RECORDING__ENABLED", "false")


@pytest.fixture(scope="session")
def sequences_dir() -> Path:
    if not SEQUENCES.is_dir():
        pytest.skip(f"shared sequences not found at {SEQUENCES}")
    return SEQUENCES
