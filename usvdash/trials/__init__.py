"""Closed-loop trials: scenarios, runner, control metrics, plots and report (``usvdash trial``)."""

from usvdash.trials.metrics import METRIC_UNITS, MetricOptions, compute_metrics
from usvdash.trials.runner import run_all, run_one
from usvdash.trials.scenarios import TrialSpec, build_specs

__all__ = ["METRIC_UNITS", "MetricOptions", "TrialSpec", "build_specs", "compute_metrics",
           "run_all", "run_one"]
