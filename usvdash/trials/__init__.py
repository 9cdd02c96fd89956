"""Closed-loop trials: scenarios, runner, control metrics, plots and report (``usvdash trial``).

Names are imported lazily (PEP 562), so ``usvdash trial --help`` loads neither the settings nor
the runner.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from usvdash.trials.metrics import METRIC_UNITS, MetricOptions, compute_metrics
    from usvdash.trials.runner import run_all, run_one
    from usvdash.trials.scenarios import TrialSpec, build_specs

_EXPORTS = {
    "METRIC_UNITS": "usvdash.trials.metrics",
    "MetricOptions": "usvdash.trials.metrics",
    "compute_metrics": "usvdash.trials.metrics",
    "run_all": "usvdash.trials.runner",
    "run_one": "usvdash.trials.runner",
    "TrialSpec": "usvdash.trials.scenarios",
    "build_specs": "usvdash.trials.scenarios",
}
__all__ = ["METRIC_UNITS", "MetricOptions", "TrialSpec", "build_specs", "compute_metrics",
           "run_all", "run_one"]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'usvdash.trials' has no attribute '{name}'")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
