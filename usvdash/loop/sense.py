"""Sense: the newest camera frame and the navigation state, read once per tick.

A frame and the control period after it see one navigation sample when they share a stamp (on
the simulator's clock they do): the IMU, DVL and LiDAR are read once, and guidance and the
controller work from the same heading.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from usvdash.pipeline.encode import encode_jpeg
from usvdash.types import CameraFrame, NavState
from usvdash.world import WorldBackend

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SensedFrame:
    """One new frame with its capture stamp (the loop's clock) and the navigation at that stamp."""

    frame: CameraFrame
    stamp_s: float
    shown_wall_s: float
    """Wall-clock time the frame was taken in (glass-to-glass latency starts here)."""
    nav: NavState
    jpeg: bytes | None = None
    """The frame as the recording keeps it, when the tracker is to see those pixels."""


@dataclass(frozen=True)
class SensedPeriod:
    """The navigation state at the start of one control period; None and a fault when the read failed."""

    now_s: float
    nav: NavState | None
    fault: str | None = None


class Sense:
    """The world's frames and navigation, one read of each per stamp."""

    def __init__(self, backend: WorldBackend, *, wall_clock: Callable[[], float] = time.time) -> None:
        self.backend = backend
        self._wall_clock = wall_clock
        self._nav_at: tuple[float, NavState] | None = None  # one reference, replaced whole

    def frame(self, *, recorded_jpeg_quality: int | None = None) -> SensedFrame | None:
        """The newest frame, or None when none is new.

        ``recorded_jpeg_quality``: the tracker is to see the pixels a recording keeps (the frame
        goes through that JPEG), so a replay reproduces its boxes.
        """
        frame = self.backend.frames.read()
        if frame is None:
            return None
        stamp_s = self.backend.now_s()  # capture time on the loop's clock (frame age starts here)
        shown_wall_s = self._wall_clock()
        nav = self._nav(stamp_s)
        jpeg = None
        if recorded_jpeg_quality is not None:
            jpeg = encode_jpeg(frame.image, recorded_jpeg_quality)
            decoded = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
            if decoded is None:
                raise ValueError("the frame's own JPEG does not decode")
            frame = dataclasses.replace(frame, image=decoded)
        return SensedFrame(frame, stamp_s, shown_wall_s, nav, jpeg)

    def period(self) -> SensedPeriod:
        """The stamp and navigation of a control period; a broken driver gives a fault, not a raise."""
        now_s = self.backend.now_s()
        try:
            return SensedPeriod(now_s, self._nav(now_s))
        except Exception as exc:  # a broken driver gives no autonomy, not a dead loop
            log.exception("navigation read failed")
            return SensedPeriod(now_s, None, f"navigation: {exc}")

    def _nav(self, stamp_s: float) -> NavState:
        held = self._nav_at
        if held is not None and held[0] == stamp_s:
            return held[1]
        nav = self.backend.nav.read(stamp_s)
        self._nav_at = (stamp_s, nav)
        return nav
