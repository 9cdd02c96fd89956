"""Runtime switching on a rendered turning boat: no frame lost, tracking kept, thread-safe, bad names refused."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from usvdash.bench.datasets import load_dataset
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.pipeline.trackers.quick_eval import read_frames, success_auc
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.types import Box


@pytest.fixture(scope="module")
def boat(rendered_sequences: Path) -> tuple[list[np.ndarray], np.ndarray]:
    """The rendered boat that turns across the image (60 frames)."""
    seq = next(s for s in load_dataset(rendered_sequences, "got10k").sequences if "fast_manoeuvre" in s.name)
    return list(read_frames(seq.frames)), seq.gt


def test_switching_mid_sequence_keeps_tracking(boat: tuple[list[np.ndarray], np.ndarray]) -> None:
    frames, gt = boat
    st = SwitchableTracker("nanotrack")
    st.init(frames[0], Box(*gt[0]))
    plan = {20: "vittrack", 40: "nanotrack3"}
    pred, names = [gt[0]], ["nanotrack"]
    for i in range(1, len(frames)):
        if i in plan:
            st.switch(plan[i])
            assert st.name == names[-1], "the switch must wait for the next update"
        r = st.update(frames[i])
        assert r.box is not None, f"frame {i} lost around a switch"
        names.append(st.name)
        pred.append(r.box.as_tuple())
        if i in plan:  # the new tracker answered for this very frame, on the target
            assert st.name == plan[i]
            assert r.box.iou(Box(*gt[i])) > 0.6
        assert not st.lost
    assert names[19] == "nanotrack" and names[20] == "vittrack" and names[-1] == "nanotrack3"
    assert st.last_update_ms > 0
    # Each tracker alone: AUC 81-87 here; a box left where it started: 49.
    assert success_auc(np.array(pred), gt) >= 70.0


def test_switch_from_another_thread(boat: tuple[list[np.ndarray], np.ndarray]) -> None:
    frames, gt = boat
    st = SwitchableTracker("vittrack")
    st.init(frames[0], Box(*gt[0]))
    go, done = threading.Event(), threading.Event()

    def operator() -> None:  # the API thread
        go.wait(5)
        st.switch("nanotrack")
        done.set()

    thread = threading.Thread(target=operator)
    thread.start()
    ious = []
    for i in range(1, 40):
        if i == 10:
            go.set()
            assert done.wait(5)
        r = st.update(frames[i])
        ious.append(r.box.iou(Box(*gt[i])) if r.box else 0.0)
    thread.join()
    assert st.name == "nanotrack" and min(ious) > 0.5


def test_bad_switch_fails_in_the_caller_and_keeps_the_tracker(boat: tuple) -> None:
    frames, gt = boat
    st = SwitchableTracker("nanotrack")
    st.init(frames[0], Box(*gt[0]))
    with pytest.raises(UnknownNameError, match="tracker 'nanotrack9' unknown; choose one of"):
        st.switch("nanotrack9")
    with pytest.raises(ConfigError, match="no parameter"):
        st.switch("csrt", not_a_param=1)
    r = st.update(frames[1])
    assert st.name == "nanotrack" and r.box is not None and r.box.iou(Box(*gt[1])) > 0.6


def test_switch_before_init_takes_the_new_tracker(boat: tuple) -> None:
    frames, gt = boat
    st = SwitchableTracker("kcf")
    st.switch("nanotrack3")
    st.init(frames[0], Box(*gt[0]))
    assert st.name == "nanotrack3" and st.last_good_box is not None
    assert st.last_good_box.as_tuple() == pytest.approx(tuple(gt[0]), abs=1e-9)  # fractional px: to rounding
    assert st.update(frames[1]).box is not None
