"""The autopilot's fence and position read over real MAVLink (usvdash.mavlink.fence, MavlinkNav's
GeoReferenced side) from the fake autopilot in its own process, on loopback."""

from __future__ import annotations

import math

import pytest

from tests.waiting import wait_for
from usvdash.fakeap.client import spawn
from usvdash.mavlink.frames import latlon_to_local_enu
from usvdash.pipeline.nav.base import GeoReferenced
from usvdash.pipeline.nav.mavlink import MavlinkNav

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize(("args", "polygons", "circles", "enabled"), [
    (["--fence-box", "40", "--fence-radius", "120"], 1, 1, True),
    ([], 0, 0, False),
])
def test_the_fence_the_datum_and_the_fix_are_read(args: list[str], polygons: int, circles: int, enabled: bool) -> None:
    with spawn(args) as fake:
        nav = MavlinkNav(fake.mavlink)
        try:
            assert isinstance(nav, GeoReferenced)
            fence = wait_for("the fence", lambda: (f := nav.fence()) is not None
                             and len(f.circles) == circles and f, 15)
            assert fence.enabled is enabled and len(fence.inclusions_deg) == polygons
            datum = wait_for("the EKF origin", nav.datum_latlon_deg, 10)
            if polygons:  # the square of half-side 40 m round the origin
                for lat, lon in fence.inclusions_deg[0]:
                    x, y = latlon_to_local_enu(lat, lon, *datum)
                    assert abs(x) == pytest.approx(40.0, abs=0.05) and abs(y) == pytest.approx(40.0, abs=0.05)
                assert fence.circles[0].radius_m == 120.0  # FENCE_RADIUS round home (the origin here)
                assert math.dist((fence.circles[0].lat_deg, fence.circles[0].lon_deg), datum) < 1e-6
            fix = wait_for("a GLOBAL_POSITION_INT fix", nav.latlon_deg, 10)
            sent = fake.truth()["global_position_int"]
            assert math.hypot(*latlon_to_local_enu(*fix, *sent)) < 1.0
        finally:
            nav.close()
