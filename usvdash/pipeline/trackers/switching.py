"""Runtime switching: swap the tracker behind a name between two frames, losing none.

``switch()`` may be called from any thread (the API's); it builds the new tracker at once, so a bad
name or parameter fails in the caller, and hands it over. The next ``update(frame)`` initialises
it on that frame from the last good box and returns its result for that same frame.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from usvdash.pipeline.trackers.base import Tracker, check_box, check_frame, check_result, clip_box
from usvdash.pipeline.trackers.loss import LossDetector, LossParams
from usvdash.pipeline.trackers.pick import MIN_PICK_CONTRAST, NOT_A_TARGET_SCORE
from usvdash.pipeline.trackers.registry import make_tracker
from usvdash.types import Box, TrackResult

MIN_INIT_SIDE_PX = 4.0


class SwitchableTracker:
    """A Tracker whose implementation can be replaced by name at runtime.

    ``loss_params`` tunes the shared loss detector; ``params`` go to the tracker.

    Attributes:
        name: the registry name of the tracker now in use.
        last_good_box: the last box the shared loss detector accepted (None before init).
        lost: whether the shared loss detector declares the target lost.
        last_update_ms: wall time of the last ``update()`` in milliseconds.
    """

    def __init__(self, name: str, *, loss_params: LossParams | None = None, **params: Any) -> None:
        self._lock = threading.Lock()
        self._tracker: Tracker = make_tracker(name, **params)
        self.name = name
        self._pending: tuple[str, Tracker] | None = None
        self._loss = LossDetector(loss_params)
        self._last_box: Box | None = None
        self._initialised = False
        self.last_update_ms = 0.0

    @property
    def last_good_box(self) -> Box | None:
        return self._loss.last_good_box

    @property
    def lost(self) -> bool:
        return self._loss.lost

    @property
    def lost_reason(self) -> str | None:
        return self._loss.reason

    @property
    def doubtful(self) -> bool:
        """The loss detector saw a bad frame and may declare the target lost soon."""
        return self._loss.doubtful

    @property
    def verdict(self) -> str:
        """``tracking``, ``doubtful`` or ``lost`` (the shared loss detector's, for the supervisor)."""
        return self._loss.verdict

    def init(self, frame: np.ndarray, box: Box) -> None:
        """Start on a new target; a pending switch is applied first."""
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None:
            self.name, self._tracker = pending
        box = check_box(box, check_frame(frame).shape)
        self._tracker.init(frame, box)
        self._loss.reset(box, frame)
        self._last_box = box
        self._initialised = True

    @property
    def pick_score(self) -> float:
        """The score of the pick's own frame (no update has run on it yet): 1 for a pick that stands
        out from the water, capped like every update after it for one that does not (``pick.py``)."""
        contrast = getattr(self._tracker, "pick_contrast", math.inf)  # a calibrated tracker measures it
        return NOT_A_TARGET_SCORE if contrast < MIN_PICK_CONTRAST else 1.0

    def reaim(self, frame: np.ndarray, box: Box) -> None:
        """Restart the tracker on ``box`` while the target is lost (where another sensor puts it).

        Unlike ``init`` the loss detector stays lost and keeps the target's last good box and
        appearance, and a calibrated score keeps the pick's reference: the new track counts only
        once it has held for ``recover_frames`` frames.
        """
        box = check_box(box, check_frame(frame).shape)
        restart = getattr(self._tracker, "restart", self._tracker.init)  # Calibrated keeps its reference
        restart(frame, box)
        self._loss.restart_from(box)
        self._last_box = box

    def switch(self, name: str, **params: Any) -> None:
        """Use tracker ``name`` from the next ``update()`` on. Raises like ``make_tracker``."""
        tracker = make_tracker(name, **params)
        with self._lock:
            self._pending = (name, tracker)

    def update(self, frame: np.ndarray) -> TrackResult:
        t0 = time.perf_counter()
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None:
            self._hand_over(frame, *pending)
        result = check_result(self._tracker.update(frame))  # TrackerFault: a crash, not a loss
        if self._initialised:
            self._loss.update(result, frame)
        if result.box is not None:
            self._last_box = result.box
        self.last_update_ms = (time.perf_counter() - t0) * 1000.0
        return result

    def _hand_over(self, frame: np.ndarray, name: str, tracker: Tracker) -> None:
        """Initialise ``tracker`` on ``frame`` from the last good (else last) box, then adopt it.

        When neither box has a usable part inside the frame, the switch waits for a later frame.
        """
        if self._initialised:
            frame = check_frame(frame)
            candidates = [b for b in (self._loss.last_good_box, self._last_box) if b is not None]
            boxes = [clip_box(b, frame.shape) for b in candidates]
            usable = [b for b in boxes if min(b.w, b.h) >= MIN_INIT_SIDE_PX]
            if not usable:
                with self._lock:
                    self._pending = self._pending or (name, tracker)
                return
            tracker.init(frame, usable[0])
            self._loss.reset(usable[0], frame)  # a re-init: the new tracker starts from this box
        self.name, self._tracker = name, tracker
