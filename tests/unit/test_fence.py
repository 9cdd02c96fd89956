"""usvdash.mavlink.fence: the autopilot's fence from its parameters and fence-mission items."""

from __future__ import annotations

import pytest

from usvdash.mavlink.fence import (
    CMD_CIRCLE_EXCLUSION,
    CMD_POLYGON_EXCLUSION,
    CMD_POLYGON_INCLUSION,
    FenceItem,
    fence_from,
)

SQUARE = [(47.0, 8.0), (47.0, 8.001), (47.001, 8.001), (47.001, 8.0)]


def items(cmd: int, ring: list[tuple[float, float]]) -> list[FenceItem]:
    return [FenceItem(cmd, float(len(ring)), lat, lon) for lat, lon in ring]


def test_polygons_circles_and_the_home_circle_are_read() -> None:
    got = fence_from([*items(CMD_POLYGON_INCLUSION, SQUARE), *items(CMD_POLYGON_EXCLUSION, SQUARE[:3]),
                      FenceItem(CMD_CIRCLE_EXCLUSION, 12.0, 47.0005, 8.0005), FenceItem(5000, 0, 47.0, 8.0)],
                     enable=1, fence_type=2 | 4, radius_m=150.0)
    assert got.enabled and got.inclusions_deg == (tuple(SQUARE),) and got.exclusions_deg == (tuple(SQUARE[:3]),)
    assert [(c.radius_m, c.inclusion) for c in got.circles] == [(12.0, False)]
    placed = got.with_home((47.2, 8.2))
    assert placed.circles[-1].lat_deg == 47.2 and placed.circles[-1].radius_m == 150.0
    assert placed.circles[-1].inclusion
    assert got.with_home(None) == got  # home unknown: no circle yet


def test_the_type_bits_decide_what_counts() -> None:
    only_circle = fence_from(items(CMD_POLYGON_INCLUSION, SQUARE), enable=1, fence_type=2, radius_m=80.0)
    assert only_circle.inclusions_deg == () and only_circle.home_radius_m == 80.0
    off = fence_from(items(CMD_POLYGON_INCLUSION, SQUARE), enable=0, fence_type=4, radius_m=80.0)
    assert not off.enabled and off.home_radius_m is None and len(off.inclusions_deg) == 1


def test_a_polygon_whose_count_disagrees_is_refused() -> None:
    short = items(CMD_POLYGON_INCLUSION, SQUARE)[:3]  # says 4 vertices, has 3
    with pytest.raises(ValueError, match="a polygon of 4 vertices"):
        fence_from(short, enable=1, fence_type=4, radius_m=0)
    with pytest.raises(ValueError, match="off the globe"):
        fence_from(items(CMD_POLYGON_INCLUSION, [(0.0, 0.0), *SQUARE[1:]]), enable=1, fence_type=4, radius_m=0)
