"""The oracle: the simulator's ground truth as a tracker, so controller trials can leave perception out.

It ignores the pixels; ``ground_truth()`` returns the world's current truth box (or None when the
target is not visible), e.g. ``lambda: world.ground_truth_box()[0]``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from usvdash.errors import ConfigError
from usvdash.pipeline.trackers.base import build_params, check_box, check_frame
from usvdash.types import Box, TrackResult


@dataclass(frozen=True)
class OracleParams:
    """The truth source."""

    ground_truth: Callable[[], Box | None] | None = None
    """Called at every update; returns the true box in pixels, or None when out of view."""

    def __post_init__(self) -> None:
        if not callable(self.ground_truth):
            raise ValueError(
                "oracle needs ground_truth=callable returning Box | None "
                f"(e.g. lambda: world.ground_truth_box()[0]), got {self.ground_truth!r}"
            )


class OracleTracker:
    """Returns ``ground_truth()`` with score 1, or (None, 0, False) when it gives None."""

    def __init__(self, params: OracleParams) -> None:
        self.params = params
        self._started = False

    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = check_frame(frame)
        check_box(box, frame.shape)
        self._started = True

    def update(self, frame: np.ndarray) -> TrackResult:
        if not self._started:
            raise RuntimeError("tracker 'oracle': call init(frame, box) before update(frame)")
        check_frame(frame)
        assert self.params.ground_truth is not None
        box = self.params.ground_truth()
        if box is None:
            return TrackResult(None, 0.0, False)
        if not isinstance(box, Box) or not box.is_finite():
            raise ConfigError(f"oracle ground_truth() must return a finite Box or None, got {box!r}")
        return TrackResult(box, 1.0, True)


def make_oracle(**params: Any) -> OracleTracker:
    """Ground truth from the simulator; params: OracleParams (ground_truth=callable)."""
    return OracleTracker(build_params(OracleParams, params, "oracle"))
