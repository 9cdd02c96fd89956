"""The tracker protocol and the input checks every family shares.

A tracker is anything with ``init(frame, box)`` and ``update(frame) -> TrackResult``. The checks live
here, once, so a bad box or frame gets the same clear message from every family (and from plug-ins
that call them).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np

from usvdash.errors import ConfigError
from usvdash.types import Box, TrackResult

NO_SCORE = -1.0
"""Score of trackers that have no confidence (OpenCV's ``getTrackingScore()`` convention)."""

BOX_TOLERANCE_PX = 1.0
"""How far an initial box may stick out of the frame (rounding of a dragged rectangle)."""


@runtime_checkable
class Tracker(Protocol):
    """A single-object visual tracker.

    ``init(frame, box)`` starts tracking the object inside ``box`` (pixels, top-left ``x, y, w, h``)
    on a BGR uint8 ``H x W x 3`` frame; ``update(frame)`` returns the box on the next frame, a score
    (``NO_SCORE`` when the family has none) and ``ok`` (False when the tracker itself reports failure).
    """

    def init(self, frame: np.ndarray, box: Box) -> None: ...

    def update(self, frame: np.ndarray) -> TrackResult: ...


def check_frame(frame: Any, *, field: str = "frame") -> np.ndarray:
    """Return ``frame`` if it is a BGR uint8 H x W x 3 array, else raise ConfigError saying why."""
    if not isinstance(frame, np.ndarray):
        raise ConfigError(f"{field} must be a numpy array (BGR uint8, H x W x 3), got {type(frame).__name__}")
    if frame.dtype != np.uint8:
        raise ConfigError(f"{field} must have dtype uint8 (BGR 0..255), got {frame.dtype}")
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise ConfigError(f"{field} must have shape H x W x 3 (BGR), got {frame.shape}")
    if frame.shape[0] < 16 or frame.shape[1] < 16:
        raise ConfigError(f"{field} must be at least 16 x 16 pixels, got {frame.shape[1]} x {frame.shape[0]}")
    return frame


def check_box(box: Box | Sequence[float], frame_shape: tuple[int, ...], *, field: str = "box") -> Box:
    """Return ``box`` as a Box if it is finite, of positive size and inside the frame.

    Raises ConfigError naming the bad value and the allowed range.
    """
    if not isinstance(box, Box):
        try:
            x, y, w, h = (float(v) for v in box)
        except (TypeError, ValueError):
            raise ConfigError(f"{field} must be a Box or (x, y, w, h), got {box!r}") from None
        box = Box(x, y, w, h)
    if not box.is_finite():
        raise ConfigError(f"{field} must be finite, got {box.as_tuple()}")
    if box.w <= 0 or box.h <= 0:
        raise ConfigError(f"{field} width and height must be > 0 px, got w={box.w}, h={box.h}")
    height_px, width_px = frame_shape[:2]
    tol = BOX_TOLERANCE_PX
    if box.x < -tol or box.y < -tol or box.x + box.w > width_px + tol or box.y + box.h > height_px + tol:
        raise ConfigError(
            f"{field} {box.as_tuple()} lies outside the {width_px} x {height_px} frame; "
            f"allowed: 0 <= x, x + w <= {width_px}, 0 <= y, y + h <= {height_px}"
        )
    return clip_box(box, frame_shape)


class TrackerFault(ValueError):
    """A tracker answered with something no working tracker returns (a NaN box, a zero-size box):
    the perception loop treats it as a crashed tracker, never as a lost target."""


def check_result(result: TrackResult) -> TrackResult:
    """``result`` if its box (when it has one) is finite with positive size and its score is finite.

    Raises:
        TrackerFault: naming the tracker and the bad values.
    """
    if not math.isfinite(result.score):
        raise TrackerFault(f"returned a non-finite score ({result.score}): a broken tracker, not a lost target")
    box = result.box
    if box is not None and not (box.is_finite() and box.w > 0 and box.h > 0):
        raise TrackerFault(f"returned a degenerate box {box.as_tuple()} (needs finite values and w, h > 0):"
                           " a broken tracker, not a lost target")
    return result


def clip_box(box: Box, frame_shape: tuple[int, ...]) -> Box:
    """The part of ``box`` inside the frame (may be empty)."""
    height_px, width_px = frame_shape[:2]
    x0, y0 = max(box.x, 0.0), max(box.y, 0.0)
    x1, y1 = min(box.x + box.w, float(width_px)), min(box.y + box.h, float(height_px))
    return Box(x0, y0, max(x1 - x0, 0.0), max(y1 - y0, 0.0))


def int_rect(box: Box) -> tuple[int, int, int, int]:
    """Integer ``(x, y, w, h)`` for OpenCV, at least 1 px wide and high."""
    x, y = int(math.floor(box.x)), int(math.floor(box.y))
    return x, y, max(int(round(box.w)), 1), max(int(round(box.h)), 1)


P = TypeVar("P")


def build_params(cls: type[P], params: Mapping[str, Any], tracker: str) -> P:
    """Instantiate the frozen params dataclass ``cls`` from ``params``; unknown keys raise ConfigError."""
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(params) - fields)
    if unknown:
        raise ConfigError(
            f"tracker '{tracker}' has no parameter(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(fields)) or '(none)'}"
        )
    try:
        return cls(**params)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"tracker '{tracker}': {exc}") from None
