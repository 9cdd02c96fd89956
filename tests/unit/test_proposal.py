"""A clicked point becomes the box of the object under it (usvdash.pipeline.proposal)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from usvdash.pipeline.proposal import propose_box
from usvdash.types import Box


def scene(x: int, y: int, w: int, h: int) -> np.ndarray:
    """Sky over sea with the horizon across the boat, a red cabin on a pale hull."""
    image = np.zeros((240, 320, 3), np.uint8)
    image[:120] = (220, 200, 170)  # sky (BGR)
    image[120:] = (120, 100, 70)  # sea
    image[y:y + h, x:x + w] = (190, 190, 195)  # hull
    image[y:y + h // 2, x + w // 4:x + 3 * w // 4] = (40, 40, 160)  # cabin
    return image


@settings(max_examples=30, deadline=None)
@given(st.integers(40, 260), st.integers(100, 130), st.integers(8, 40), st.integers(6, 30),
       st.floats(0.2, 0.8), st.floats(0.2, 0.8))
def test_a_click_on_the_boat_gives_its_box(x: int, y: int, w: int, h: int, fx: float, fy: float) -> None:
    image = scene(x, y, w, h)
    box = propose_box(image, x + fx * w, y + fy * h, radius_px=max(w, h) + 10)
    assert box.iou(Box(x, y, w, h)) > 0.7, (box, (x, y, w, h))


def test_a_click_on_open_water_gives_the_window() -> None:
    image = scene(10, 110, 10, 10)
    box = propose_box(image, 250, 200, radius_px=20)
    assert box == Box(230.0, 180.0, 41.0, 41.0)
