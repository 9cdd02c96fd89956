"""Tracker benchmark: datasets -> runner (result files) -> scoring/metrics -> report.

    from usvdash.bench import load_dataset, run_benchmark, evaluate, write_report

Names are imported lazily, so ``import usvdash.bench`` pulls in neither Dask nor matplotlib.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "load_dataset": "usvdash.bench.datasets",
    "Sequence": "usvdash.bench.datasets",
    "Dataset": "usvdash.bench.datasets",
    "score_sequences": "usvdash.bench.metrics",
    "summarize": "usvdash.bench.metrics",
    "got10k_scores": "usvdash.bench.metrics",
    "run_benchmark": "usvdash.bench.runner",
    "evaluate": "usvdash.bench.scoring",
    "write_report": "usvdash.bench.report",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'usvdash.bench' has no attribute '{name}'")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
