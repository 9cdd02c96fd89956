"""The paper's figures: success, precision and normalized-precision plots, and AUC against FPS.

Drawn on ``matplotlib.figure.Figure`` with the Agg canvas (no pyplot state), so plotting is safe
from any thread and needs no display.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from usvdash.bench.metrics import CENTER_THRESHOLDS_PX, IOU_THRESHOLDS, NORM_THRESHOLDS
from usvdash.bench.scoring import TrackerScore

_CURVES = {
    "success": ("Success plot", "Overlap threshold", "Overlap precision [%]", IOU_THRESHOLDS,
                "success_curve", "auc", "AUC"),
    "precision": ("Precision plot", "Location error threshold [px]", "Distance precision [%]",
                  CENTER_THRESHOLDS_PX, "precision_curve", "precision", "P@20"),
    "norm_precision": ("Normalized precision plot", "Normalized location error threshold",
                       "Distance precision [%]", NORM_THRESHOLDS, "norm_precision_curve",
                       "norm_precision", "NP@0.2"),
}


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def curve_plot(kind: str, scores: Sequence[TrackerScore], path: Path, title_suffix: str = "") -> Path:
    """One of ``success``, ``precision``, ``norm_precision``; legend sorted by the plot's score."""
    title, xlabel, ylabel, thresholds, attr, key, label = _CURVES[kind]
    fig = Figure(figsize=(6.0, 4.5))
    ax = fig.add_subplot()
    for score in sorted(scores, key=lambda s: -getattr(s.summary, key)):
        value = getattr(score.summary, key)
        ax.plot(thresholds, getattr(score.summary, attr), linewidth=2,
                label=f"{score.name} [{label} {value:.1f}]")
    ax.set(title=title + title_suffix, xlabel=xlabel, ylabel=ylabel, ylim=(0, 100),
           xlim=(float(thresholds[0]), float(thresholds[-1])))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left" if kind == "success" else "lower right", fontsize=8)  # as pytracking
    return _save(fig, path)


def speed_plot(scores: Sequence[TrackerScore], path: Path) -> Path:
    """AUC against FPS per tracker (log FPS axis): the accuracy / onboard-compute trade-off."""
    fig = Figure(figsize=(6.0, 4.5))
    ax = fig.add_subplot()
    fps = [s.fps if math.isfinite(s.fps) and s.fps > 0 else np.nan for s in scores]
    for i, (score, f) in enumerate(zip(scores, fps, strict=True)):
        ax.scatter([f], [score.summary.auc], s=60)
        ax.annotate(score.name, (f, score.summary.auc), textcoords="offset points",
                    xytext=(6, 5 if i % 2 == 0 else -13))  # alternate, so neighbours stay legible
    finite = [f for f in fps if np.isfinite(f)] + [30.0]
    ax.set_xscale("log")
    ax.set_xlim(min(finite) / 1.6, max(finite) * 1.6)
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.axvline(30.0, color="grey", linestyle="--", linewidth=1, label="30 FPS (camera rate)")
    ax.set(title="Accuracy vs speed", xlabel="Speed [FPS, log scale]", ylabel="AUC [%]", ylim=(0, 100))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)
