"""The paper's figures, per scenario x sea x tracker (first seed): trajectories per controller,
heading and pixel error over time, and left/right thrust over time per controller (matplotlib Agg)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType

import numpy as np


def _plt() -> ModuleType:  # Agg, set before pyplot is imported anywhere in this process
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _heading_error(s: Mapping[str, np.ndarray]) -> np.ndarray:
    los = np.arctan2(s["ctl_ty"] - s["ctl_y"], s["ctl_tx"] - s["ctl_x"]) - s["ctl_psi"]
    return np.degrees(np.arctan2(np.sin(los), np.cos(los)))


def plot_group(
    title: str, runs: Mapping[str, Mapping[str, np.ndarray]], out_dir: Path, stem: str
) -> list[Path]:
    """Three PNGs for one condition; ``runs`` maps controller name -> series. Returns the paths."""
    plt = _plt()
    names: Sequence[str] = list(runs)
    paths = []

    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.2), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        s = runs[name]
        ax.plot(s["ctl_tx"], s["ctl_ty"], "k--", lw=1.2, label="target")
        ax.plot(s["ctl_x"], s["ctl_y"], lw=1.5, label="USV")
        ax.plot(s["ctl_x"][0], s["ctl_y"][0], "o", ms=4)
        ax.plot(s["ctl_tx"][0], s["ctl_ty"][0], "ks", ms=4)
        ax.set_title(name)
        ax.set_xlabel("x east (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("y north (m)")
    axes[0][0].legend(loc="best", fontsize=8)
    fig.suptitle(f"Trajectories: {title}")
    fig.tight_layout()
    paths.append(out_dir / f"traj_{stem}.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)

    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for name in names:
        s = runs[name]
        ax1.plot(s["ctl_t"], _heading_error(s), lw=1, label=name)
        ax2.plot(s["cam_t"], s["cam_px"], lw=1, label=name)
        ax3.plot(s["cam_t"], s["cam_range"] - float(s["meta_standoff_m"]), lw=1, label=name)
    ax1.set_ylabel("heading error (deg)")
    ax2.set_ylabel("pixel error x (px)")
    ax3.set_ylabel("range - stand-off (m)")
    ax3.set_xlabel("t (s)")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    ax1.legend(loc="best", fontsize=8)
    fig.suptitle(f"Errors: {title}")
    fig.tight_layout()
    paths.append(out_dir / f"errors_{stem}.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.4 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        s = runs[name]
        ax.plot(s["ctl_t"], s["ctl_left"], lw=0.8, label="T_L")
        ax.plot(s["ctl_t"], s["ctl_right"], lw=0.8, label="T_R")
        ax.set_ylabel(f"{name} (N)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"Thrust: {title}")
    fig.tight_layout()
    paths.append(out_dir / f"thrust_{stem}.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    return paths
