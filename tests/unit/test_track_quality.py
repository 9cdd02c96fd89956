"""track_quality: none | tracking | doubtful | lost from one tracker update, the previous box, the frame."""

from __future__ import annotations

import math

import pytest

from usvdash.pipeline.track_quality import (
    TrackQualityMonitor,
    TrackQualityParams,
    assess_track,
)
from usvdash.types import Box, TrackResult

FRAME = (480, 640, 3)
BOAT = Box(300, 220, 60, 30)


def test_no_target_is_none() -> None:
    q = assess_track(None, None, FRAME, lost=False)
    assert (q.state, q.reason) == ("none", None)


def test_a_confident_plausible_box_is_tracking() -> None:
    q = assess_track(TrackResult(BOAT, 0.9, True), Box(298, 221, 58, 29), FRAME, lost=False)
    assert (q.state, q.reason) == ("tracking", None)


def test_the_loss_detector_wins() -> None:
    q = assess_track(TrackResult(BOAT, 0.9, True), BOAT, FRAME, lost=True, lost_reason="appearance changed")
    assert (q.state, q.reason) == ("lost", "appearance changed")
    assert assess_track(TrackResult(BOAT, 0.9, True), BOAT, FRAME, lost=True).reason


@pytest.mark.parametrize("track", [TrackResult(None, 0.0, False), TrackResult(BOAT, 0.9, False),
                                   TrackResult(Box(1, 2, math.nan, 4), 0.9, True)])
def test_no_box_or_a_failed_update_is_lost(track: TrackResult) -> None:
    q = assess_track(track, BOAT, FRAME, lost=False)
    assert q.state == "lost" and q.reason == "the tracker reports no box"


def test_a_box_over_a_quarter_of_the_frame_is_doubtful() -> None:
    big = Box(0, 0, 400, 300)  # 39 % of 640x480
    q = assess_track(TrackResult(big, 0.95, True), big, FRAME, lost=False)
    assert q.state == "doubtful" and q.reason == "box covers 39% of the frame"


def test_a_frame_wide_sliver_is_doubtful() -> None:
    sliver = Box(0, 200, 600, 20)  # 4 % of the area, but 94 % of the width
    q = assess_track(TrackResult(sliver, 0.95, True), sliver, FRAME, lost=False)
    assert q.state == "doubtful" and "spans 94% of the frame" in (q.reason or "")


@pytest.mark.parametrize(("prev", "ratio"), [(Box(300, 220, 30, 15), "4.00"), (Box(280, 200, 120, 60), "0.25")])
def test_a_size_jump_between_frames_is_doubtful(prev: Box, ratio: str) -> None:
    q = assess_track(TrackResult(BOAT, 0.95, True), prev, FRAME, lost=False)
    assert q.state == "doubtful" and q.reason == f"box size jumped x{ratio} in one frame"


def test_low_confidence_is_doubtful_but_no_score_is_judged_on_the_box() -> None:
    q = assess_track(TrackResult(BOAT, 0.12, True), BOAT, FRAME, lost=False)
    assert q.state == "doubtful" and q.reason == "low confidence 0.12 (< 0.35)"
    # OpenCV's MIL/KCF/CSRT give -1: no confidence to judge, the box is fine -> tracking.
    assert assess_track(TrackResult(BOAT, -1.0, True), BOAT, FRAME, lost=False).state == "tracking"
    assert assess_track(TrackResult(BOAT, math.nan, True), BOAT, FRAME, lost=False).state == "tracking"


def test_params_are_checked_by_name() -> None:
    with pytest.raises(ValueError, match="TrackQualityParams.max_area_ratio out of range, got 0.5"):
        TrackQualityParams(max_area_ratio=0.5)


def test_monitor_remembers_the_previous_box_and_forgets_it_without_a_target() -> None:
    mon = TrackQualityMonitor()
    assert mon.update(TrackResult(Box(300, 220, 20, 10), 0.9, True), FRAME, lost=False).state == "tracking"
    assert mon.update(TrackResult(BOAT, 0.9, True), FRAME, lost=False).state == "doubtful"  # x9 area
    assert mon.update(TrackResult(BOAT, 0.9, True), FRAME, lost=False).state == "tracking"
    assert mon.update(None, FRAME, lost=False).state == "none"
    assert mon.update(TrackResult(Box(300, 220, 20, 10), 0.9, True), FRAME, lost=False).state == "tracking"
    assert mon.last.state == "tracking"


def test_judge_is_never_better_than_the_supervisors_verdict() -> None:
    mon = TrackQualityMonitor()
    good = TrackResult(BOAT, 0.9, True)
    assert mon.judge(good, FRAME, "tracking", None).state == "tracking"
    q = mon.judge(good, FRAME, "doubtful", "score under 0.3")
    assert (q.state, q.reason) == ("doubtful", "score under 0.3")
    assert mon.judge(good, FRAME, "lost", "box left the image").state == "lost"
    huge = TrackResult(Box(0, 0, 500, 400), 0.9, True)
    q = mon.judge(huge, FRAME, "tracking", None)  # the supervisor still trusts it; the page warns
    assert q.state == "doubtful" and "of the frame" in (q.reason or "")
    assert mon.judge(None, FRAME, "none", None).state == "none"


def test_a_new_pick_is_no_jump_from_the_last_targets_box() -> None:
    mon = TrackQualityMonitor()
    assert mon.update(TrackResult(Box(300, 220, 20, 10), 0.9, True), FRAME, lost=False).state == "tracking"
    mon.new_pick()  # the operator picked the boat: its box is 9 times the old one's, and no jump
    assert mon.update(TrackResult(BOAT, 0.9, True), FRAME, lost=False).state == "tracking"
