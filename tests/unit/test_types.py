"""Core value types: angle wrapping, boxes, intrinsics (properties, not examples only)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvdash.types import Box, CameraIntrinsics, wrap_angle

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
coord = st.floats(min_value=-1000, max_value=1000, allow_nan=False)
size = st.one_of(st.just(0.0), st.floats(min_value=1e-3, max_value=500))  # pixels: no sub-1e-3 slivers
boxes = st.builds(Box, coord, coord, size, size)


@given(finite)
def test_wrap_angle_lands_in_half_open_interval_and_keeps_the_direction(angle: float) -> None:
    wrapped = wrap_angle(angle)
    assert -math.pi < wrapped <= math.pi
    assert math.cos(wrapped) == pytest.approx(math.cos(angle), abs=1e-6)
    assert math.sin(wrapped) == pytest.approx(math.sin(angle), abs=1e-6)


def test_wrap_angle_edges() -> None:
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi  # -pi is outside (-pi, pi]
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


@given(boxes, boxes)
def test_iou_is_symmetric_and_bounded(a: Box, b: Box) -> None:
    assert a.iou(b) == pytest.approx(b.iou(a))
    assert 0.0 <= a.iou(b) <= 1.0 + 1e-12


@given(boxes)
def test_iou_with_itself_is_one_unless_empty(a: Box) -> None:
    assert a.iou(a) == (pytest.approx(1.0) if a.area > 0 else 0.0)


@given(coord, coord, coord, coord)
def test_from_corners_is_order_independent(x0: float, y0: float, x1: float, y1: float) -> None:
    a, b = Box.from_corners(x0, y0, x1, y1), Box.from_corners(x1, y1, x0, y0)
    assert a == b and a.w >= 0 and a.h >= 0


def test_from_normalized_and_center() -> None:
    box = Box.from_normalized(0.25, 0.5, 0.75, 1.0, 640, 480)
    assert box.as_tuple() == (160.0, 240.0, 320.0, 240.0)
    assert box.center == (320.0, 360.0)
    assert not Box(0, 0, math.nan, 1).is_finite()


def test_intrinsics_from_hfov() -> None:
    cam = CameraIntrinsics.from_hfov(640, 480, 60.0)
    assert cam.fx_px == pytest.approx(320 / math.tan(math.radians(30)))
    assert (cam.cx_px, cam.cy_px) == (320.0, 240.0) and cam.fy_px == cam.fx_px
