"""A pick is selected from the moment it is made: also while the tracker initialises on it.

The status (and the GCS camera's acknowledgement checks) read ``target_selected`` from another
thread; a pick taken from the queue but not yet initialised must not read as "no target".
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from usvdash.config import GuidanceSettings
from usvdash.pipeline.guidance import Guidance
from usvdash.pipeline.perception import Perception
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.types import Box, CameraFrame, CameraIntrinsics, NavState


def test_target_selected_holds_through_the_trackers_init_and_a_clear_ends_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    tracker = SwitchableTracker("csrt")
    started, release = threading.Event(), threading.Event()
    real_init = tracker.init

    def slow_init(image: np.ndarray, box: Box) -> Any:
        started.set()
        assert release.wait(5.0)
        return real_init(image, box)

    monkeypatch.setattr(tracker, "init", slow_init)
    perception = Perception(tracker, Guidance(GuidanceSettings()))
    image = np.zeros((120, 160, 3), np.uint8)
    image[40:80, 60:100] = 200
    frame = CameraFrame(image=image, t_s=0.0, intrinsics=CameraIntrinsics.from_hfov(160, 120, 60.0))
    nav = NavState(t_s=0.0, psi_rad=0.0, r_rad_s=0.0, u_m_s=0.0)
    assert not perception.target_selected
    perception.select_target(Box(60.0, 40.0, 40.0, 40.0))
    assert perception.target_selected  # pending
    step = threading.Thread(target=perception.step, args=(frame, 0.0, nav))
    step.start()
    try:
        assert started.wait(5.0)
        assert perception.target_selected  # taken from the queue, init not done: still selected
    finally:
        release.set()
        step.join(5.0)
    assert perception.target_selected  # initialised
    perception.clear_target()
    assert not perception.target_selected
