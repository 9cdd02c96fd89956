"""The fused tracker: arbitration by calibrated score, agreement, re-initialising a drifted member."""

from __future__ import annotations

import numpy as np
import pytest

from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import make_tracker
from usvdash.pipeline.trackers.fusion import Fusion, FusionParams
from usvdash.types import Box, TrackResult

FRAME = np.zeros((120, 160, 3), np.uint8)


class Scripted:
    """A member that plays back (box, score) pairs and records its inits."""

    def __init__(self, script: list[tuple[Box, float]]) -> None:
        self.script, self.i = script, 0
        self.inits: list[Box] = []

    def init(self, frame: np.ndarray, box: Box) -> None:
        self.inits.append(box)

    def update(self, frame: np.ndarray) -> TrackResult:
        box, score = self.script[min(self.i, len(self.script) - 1)]
        self.i += 1
        return TrackResult(box, score, True)


def test_confident_member_wins_and_a_drifted_one_is_reinitialised() -> None:
    target, water = Box(50, 50, 20, 20), Box(120, 10, 20, 20)
    good = Scripted([(target, 0.9)] * 6)
    drifted = Scripted([(water, 0.2)] * 6)
    fusion = Fusion(FusionParams(members=("a", "b"), reinit_frames=3), [good, drifted])
    fusion.init(FRAME, target)
    results = [fusion.update(FRAME) for _ in range(3)]
    assert all(r.box == target for r in results) and fusion.winner == "a"
    assert drifted.inits[-1] == target and fusion.reinits == [0, 1]


def test_agreeing_members_average_and_raise_the_score() -> None:
    a = Scripted([(Box(50, 50, 20, 20), 0.6)])
    b = Scripted([(Box(52, 50, 20, 20), 0.6)])
    fusion = Fusion(FusionParams(members=("a", "b")), [a, b])
    fusion.init(FRAME, Box(50, 50, 20, 20))
    r = fusion.update(FRAME)
    assert r.box is not None and r.box.x == pytest.approx(51.0)
    assert r.score == pytest.approx(1 - 0.4 * 0.4)


def test_reduced_rate_member_runs_every_nth_frame() -> None:
    a, b = Scripted([(Box(50, 50, 20, 20), 0.5)]), Scripted([(Box(50, 50, 20, 20), 0.9)])
    fusion = Fusion(FusionParams(members=("a", "b"), every=(1, 3)), [a, b])
    fusion.init(FRAME, Box(50, 50, 20, 20))
    for _ in range(6):
        fusion.update(FRAME)
    assert (a.i, b.i) == (6, 2)


def test_bad_params_name_the_field() -> None:
    with pytest.raises(ConfigError, match="members must name at least 2 trackers"):
        make_tracker("fusion", members=["lightfc"])
    with pytest.raises(ConfigError, match="every must give one period >= 1 per member"):
        make_tracker("fusion", every=[1])
