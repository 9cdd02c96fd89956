"""The 3D view's avoidance layer (``viz.scene.Scene3D``) on a real viser server on 127.0.0.1."""

from __future__ import annotations

import math

from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.viz.scene import Scene3D


def _sample(detour: list[tuple[float, float]]) -> dict:
    return {
        "usv": {"x_m": 10.0, "y_m": 5.0, "psi_rad": math.pi / 2},
        "avoidance": {"scan": None, "tracks": [], "chosen_rel_rad": -0.5, "detour_m": detour},
    }


def test_the_way_round_is_drawn_and_taken_away_when_the_way_is_open() -> None:
    scene = Scene3D(TelemetryBus(), port=0)
    try:
        scene._update_avoidance(_sample([(0.0, 0.0), (2.0, -3.0), (6.0, -4.0)]))
        assert scene._shown_detour
        scene._update_avoidance(_sample([]))
        assert not scene._shown_detour
        scene._update_avoidance(_sample([(0.0, 0.0)]))  # one point is no way: nothing drawn
        assert not scene._shown_detour
    finally:
        scene.close()
