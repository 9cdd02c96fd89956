"""A pick on open water must not read as a confident track: real trackers on the simulator's frames."""

from __future__ import annotations

import numpy as np
import pytest

from usvdash.config import load_settings
from usvdash.pipeline.track_quality import TrackQualityParams
from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.calibration import Calibrated
from usvdash.pipeline.trackers.pick import MIN_PICK_CONTRAST, NOT_A_TARGET_SCORE, pick_contrast
from usvdash.presets import apply_preset
from usvdash.sim.world import World
from usvdash.types import Box, Thrust

DOUBTFUL = TrackQualityParams().min_score  # the page's amber box and the armed alarm start under it


def rendered_with_truth(preset: str, frames: int = 30) -> tuple[list[np.ndarray], list[Box]]:
    """The simulator's camera over ``frames`` frames at 15 fps, and the boat's true box on each."""
    world = World(apply_preset(load_settings().sim, preset), seed=0)
    images, truths = [], []
    for _ in range(frames):
        world.step(Thrust(0.0, 0.0), 1 / 15)
        images.append(world.render().image)
        truth, _ = world.ground_truth_box()
        assert truth is not None, "the boat must be in view"
        truths.append(truth)
    return images, truths


def rendered(preset: str, frames: int = 30) -> tuple[list[np.ndarray], Box]:
    """The simulator's camera over ``frames`` frames at 15 fps, and the boat's true box on the first."""
    images, truths = rendered_with_truth(preset, frames)
    return images, truths[0]


@pytest.fixture(scope="module")
def calm_with_truth() -> tuple[list[np.ndarray], list[Box]]:
    return rendered_with_truth("calm")


@pytest.fixture(scope="module")
def calm(calm_with_truth: tuple[list[np.ndarray], list[Box]]) -> tuple[list[np.ndarray], Box]:
    return calm_with_truth[0], calm_with_truth[1][0]


@pytest.mark.parametrize("name", ["nanotrack", "vittrack"])
@pytest.mark.parametrize("side", [-1, 1])
def test_a_pick_beside_the_boat_stays_doubtful_and_one_on_it_reads_high(
        name: str, side: int, calm_with_truth: tuple[list[np.ndarray], list[Box]]) -> None:
    """The issue's case: a drag that landed ~30 px beside the boat read "tracking 1.00" on empty sea.
    A box on the water never reads confident; one the tracker has itself moved onto the boat
    (VitTrack's search finds it 30 px away) may, since it then is on the target."""
    frames, truths = calm_with_truth
    boat = truths[0]
    beside = Box(boat.x + side * (boat.w + 30), boat.y, boat.w, boat.h)  # a gap of 30 px to the boat
    on_water, on_boat = make_tracker(name), make_tracker(name)
    assert isinstance(on_water, Calibrated) and isinstance(on_boat, Calibrated)
    on_water.init(frames[0], beside)
    on_boat.init(frames[0], boat)
    water = [on_water.update(f) for f in frames[1:]]
    target = [on_boat.update(f).score for f in frames[1:]]
    confident_off_the_boat = [
        i for i, r in enumerate(water, 1)
        if r.score >= DOUBTFUL and (r.box is None or r.box.iou(truths[i]) < 0.3)
    ]
    assert not confident_off_the_boat, [(r.score, r.box) for r in water]
    assert max(r.score for r in water[:5]) <= NOT_A_TARGET_SCORE  # while the box is on the water
    assert np.median(target) > 0.8, target
    assert min(on_water.raw_score, 1.0) > 0.1  # not that the tracker gave up: its raw score alone says nothing


def test_the_cap_holds_through_a_restart_and_a_new_pick_on_the_boat_lifts_it(
        calm: tuple[list[np.ndarray], Box]) -> None:
    frames, boat = calm
    tracker = make_tracker("nanotrack")
    assert isinstance(tracker, Calibrated)
    tracker.init(frames[0], Box(boat.x - boat.w - 40, boat.y, boat.w, boat.h))
    tracker.update(frames[1])
    tracker.restart(frames[2], boat)  # the live core's re-aim keeps the operator's pick's judgement
    assert tracker.update(frames[3]).score <= NOT_A_TARGET_SCORE
    tracker.init(frames[4], boat)  # the operator picks again, on the boat
    assert tracker.update(frames[5]).score > 0.8


def test_a_pick_mostly_below_the_boat_is_capped_until_the_tracker_centres_on_it() -> None:
    """A lagging drag (the boat bobs): the box starts on the water under the boat, the tracker pulls it
    onto the boat, and from then the track reads as one; a pick 30 px beside it stays capped."""
    frames, boat = rendered("calm", frames=60)
    low = Box(boat.x, boat.y + 0.7 * boat.h, boat.w, boat.h)
    beside = Box(boat.x + boat.w + 30, boat.y, boat.w, boat.h)
    assert pick_contrast(frames[0], low) < MIN_PICK_CONTRAST
    lagging, on_water = make_tracker("nanotrack"), make_tracker("nanotrack")
    lagging.init(frames[0], low)
    on_water.init(frames[0], beside)
    lagged = [lagging.update(f).score for f in frames[1:]]
    water = [on_water.update(f).score for f in frames[1:]]
    assert max(lagged[:5]) <= NOT_A_TARGET_SCORE  # capped while the box is still on the water
    assert np.median(lagged[30:]) > 0.8, lagged
    assert max(water) <= NOT_A_TARGET_SCORE, water


def test_pick_contrast_separates_the_boat_from_the_sea_in_a_storm() -> None:
    frames, boat = rendered("storm", frames=1)
    assert pick_contrast(frames[0], boat) >= MIN_PICK_CONTRAST
    cx, cy = boat.center
    assert pick_contrast(frames[0], Box(cx - boat.w, cy - boat.h, 2 * boat.w, 2 * boat.h)) >= MIN_PICK_CONTRAST  # loose
    for dx in (-(boat.w + 30), boat.w + 30, 2 * boat.w + 60):
        assert pick_contrast(frames[0], Box(boat.x + dx, boat.y, boat.w, boat.h)) < MIN_PICK_CONTRAST


def test_pick_contrast_of_a_box_off_the_frame_or_filling_it() -> None:
    frame = np.full((48, 64, 3), 90, np.uint8)
    assert pick_contrast(frame, Box(100, 100, 10, 10)) == 0.0  # nothing of it in the frame
    assert pick_contrast(frame, Box(0, 0, 64, 48)) == float("inf")  # no ring to compare with: not judged
    frame[20:28, 30:40] = (240, 240, 240)
    assert pick_contrast(frame, Box(30, 20, 10, 8)) >= MIN_PICK_CONTRAST
    assert pick_contrast(frame[..., 0], Box(30, 20, 10, 8)) >= MIN_PICK_CONTRAST  # grey frames too


def test_the_picks_own_frame_is_capped_too(calm_with_truth: tuple[list[np.ndarray], list[Box]]) -> None:
    """The frame the tracker is initialised on reads the pick's score, not 1.00: the page showed
    "1.00" on empty sea for that one frame."""
    from usvdash.config import GuidanceSettings
    from usvdash.pipeline.guidance import Guidance
    from usvdash.pipeline.perception import Perception
    from usvdash.pipeline.trackers.switching import SwitchableTracker
    from usvdash.types import CameraFrame, CameraIntrinsics, NavState

    frames, truths = calm_with_truth
    boat = truths[0]
    h_px, w_px = frames[0].shape[:2]
    frame = CameraFrame(frames[0], 0.0, CameraIntrinsics.from_hfov(w_px, h_px, 60.0))
    nav = NavState(t_s=0.0, psi_rad=0.0)
    scores = {}
    for where, box in (("water", Box(boat.x + boat.w + 30, boat.y, boat.w, boat.h)), ("boat", boat)):
        perception = Perception(SwitchableTracker("nanotrack"), Guidance(GuidanceSettings()))
        perception.select_target(box)
        track = perception.step(frame, 0.0, nav).track
        assert track is not None
        scores[where] = track.score
    assert scores == {"water": NOT_A_TARGET_SCORE, "boat": 1.0}
