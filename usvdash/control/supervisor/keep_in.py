"""The keep-in area (geofence): where the boat may go under autonomy, and where it would stop.

The area is a GeoJSON polygon in the local frame (metres, x east, y north; holes allowed) and/or
a circle of ``max_distance_m`` around the start point (the first position the supervisor saw).
``KeepIn.view`` turns one navigation fix into a ``KeepInView``, the gate's input: whether the boat
is inside, whether the straight path to where it would stop coasting at zero thrust stays inside,
and whether the target's estimate is inside. The gate (``gate.py``, rule 5a) decides on it; the
latch (holding until the target is back inside) is kept here, set from the gate's decision.
Plain numpy and no state in the geometry, so each rule is tested on its own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

Point = tuple[float, float]
Ring = tuple[Point, ...]

MAX_POSITIONS = 10_000
"""Most positions a polygon may have (all rings together): a fence, not a coastline."""
STOP_SPEED_M_S = 0.1
"""Below this speed a boat counts as stopped (no margin ahead), and quadratic drag alone counts as
stopping it here (it never does on its own)."""
REACTION_S = 0.05
"""Added to the thrusters' lag: the thrust still in flight when the gate first says zero (a control
period at 20 Hz or faster)."""


# ---------------------------------------------------------------- GeoJSON in
def parse_polygon(obj: Any, field: str = "area") -> tuple[Ring, ...]:
    """The rings (exterior first, then holes; each closed) of a GeoJSON Polygon or a Feature of one.

    Raises:
        ValueError: one line naming the field (``area.coordinates[0][2]``) and what is wrong.
    """
    if isinstance(obj, dict) and obj.get("type") == "Feature":
        return parse_polygon(obj.get("geometry"), f"{field}.geometry")
    if not isinstance(obj, dict):
        raise ValueError(f"{field}: must be a GeoJSON Polygon object, got {type(obj).__name__}")
    if obj.get("type") != "Polygon":
        raise ValueError(f"{field}.type: must be 'Polygon' (or a 'Feature' of one), got {obj.get('type')!r}")
    coords = obj.get("coordinates")
    if not isinstance(coords, list) or not coords:
        raise ValueError(f"{field}.coordinates: must be a non-empty list of rings")
    if sum(len(r) if isinstance(r, list) else 0 for r in coords) > MAX_POSITIONS:
        raise ValueError(f"{field}.coordinates: more than {MAX_POSITIONS} positions")
    rings = tuple(_ring(r, f"{field}.coordinates[{k}]") for k, r in enumerate(coords))
    if abs(_signed_area_m2(rings[0])) < 1e-6:
        raise ValueError(f"{field}.coordinates[0]: the exterior ring encloses no area")
    return rings


def _ring(raw: Any, field: str) -> Ring:
    if not isinstance(raw, list):
        raise ValueError(f"{field}: must be a list of [x, y] positions")
    points: list[Point] = []
    for j, p in enumerate(raw):
        ok = (isinstance(p, list | tuple) and len(p) in (2, 3)
              and all(isinstance(v, int | float) and not isinstance(v, bool) for v in p))
        if not ok or not all(math.isfinite(float(v)) for v in p[:2]):
            raise ValueError(f"{field}[{j}]: a position must be [x_m, y_m] with finite numbers, got {p!r}")
        points.append((float(p[0]), float(p[1])))
    if len(points) < 4:
        raise ValueError(f"{field}: a ring needs at least 4 positions (first = last), got {len(points)}")
    if points[0] != points[-1]:
        raise ValueError(f"{field}: a ring must be closed (last position = first), got {points[0]} and {points[-1]}")
    return tuple(points)


def _signed_area_m2(ring: Ring) -> float:
    return 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(ring, ring[1:], strict=False))


def to_geojson(rings: Sequence[Ring]) -> dict[str, Any]:
    """The GeoJSON Polygon of ``rings`` (for settings, the status and the recording)."""
    return {"type": "Polygon", "coordinates": [[list(p) for p in r] for r in rings]}


# ---------------------------------------------------------------- geometry
def point_in_ring(p: Point, ring: Ring) -> bool:
    """Even-odd ray cast; a point on an edge may count either way (the margin covers it)."""
    x, y = p
    inside = False
    for (x0, y0), (x1, y1) in zip(ring, ring[1:], strict=False):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def point_in_polygon(p: Point, rings: Sequence[Ring]) -> bool:
    """Inside the exterior ring and outside every hole."""
    return point_in_ring(p, rings[0]) and not any(point_in_ring(p, h) for h in rings[1:])


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def segments_cross(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Whether segments ab and cd intersect (touching counts)."""
    d1, d2, d3, d4 = _cross(c, d, a), _cross(c, d, b), _cross(a, b, c), _cross(a, b, d)
    if ((d1 > 0) != (d2 > 0) and d1 * d2 != 0) and ((d3 > 0) != (d4 > 0) and d3 * d4 != 0):
        return True

    def on(p: Point, q: Point, r: Point) -> bool:  # r on segment pq, given collinear
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    return ((d1 == 0 and on(c, d, a)) or (d2 == 0 and on(c, d, b))
            or (d3 == 0 and on(a, b, c)) or (d4 == 0 and on(a, b, d)))


def path_inside(a: Point, b: Point, rings: Sequence[Ring]) -> bool:
    """Whether the straight path from ``a`` to ``b`` stays in the polygon (both ends in, no edge crossed)."""
    if not (point_in_polygon(a, rings) and point_in_polygon(b, rings)):
        return False
    return not any(segments_cross(a, b, p, q) for r in rings for p, q in zip(r, r[1:], strict=False))


def coast_distance_m(u_m_s: float, mass_kg: float, drag_lin_n_s_m: float, drag_quad_n_s2_m2: float,
                     stop_m_s: float = 0.0) -> float:
    """How far a boat at ``u_m_s`` coasts at zero thrust down to ``stop_m_s``: ``m u' = -(d1 u + d2 u^2)``
    integrates to ``(m / d2) ln((d1 + d2 u) / (d1 + d2 u_stop))`` (``m (u - u_stop) / d1`` with no quadratic
    drag). With no linear drag the distance to a standstill is infinite: it counts to ``STOP_SPEED_M_S``."""
    u = abs(u_m_s)
    if not math.isfinite(u):
        return math.inf
    if u <= stop_m_s:
        return 0.0
    if drag_quad_n_s2_m2 <= 0:
        return math.inf if drag_lin_n_s_m <= 0 else mass_kg * (u - stop_m_s) / drag_lin_n_s_m
    if drag_lin_n_s_m <= 0:
        stop = max(stop_m_s, STOP_SPEED_M_S)
        return mass_kg / drag_quad_n_s2_m2 * math.log(u / stop) if u > stop else 0.0
    d1, d2 = drag_lin_n_s_m, drag_quad_n_s2_m2
    return mass_kg / d2 * math.log((d1 + d2 * u) / (d1 + d2 * stop_m_s))


# ---------------------------------------------------------------- the gate's input
@dataclass(frozen=True)
class KeepInView:
    """Where the boat stands against the keep-in area in one control period (the gate's input).

    ``inside``: the boat's position is inside (False too when the position is unknown:
    ``position_known``); ``stops_inside``: the straight path to where it would stop coasting,
    ``stop_distance_m`` plus the margin ahead along its surge (none when stopped), stays inside; ``target_inside``:
    the target's estimated position is inside (None: no estimate); ``latched``: a keep-in hold is
    on from an earlier period (it lasts until the target is back inside).
    """

    inside: bool
    stops_inside: bool
    stop_distance_m: float
    target_inside: bool | None
    latched: bool = False
    position_known: bool = True


@dataclass(frozen=True)
class KeepInArea:
    """A polygon (rings in local metres) and/or a distance from the start point; both optional."""

    rings: tuple[Ring, ...] = ()
    max_distance_m: float | None = None
    margin_m: float = 1.0

    @property
    def active(self) -> bool:
        return bool(self.rings) or self.max_distance_m is not None

    def contains(self, p: Point, start: Point | None) -> bool:
        if self.rings and not point_in_polygon(p, self.rings):
            return False
        if self.max_distance_m is not None:
            return start is not None and math.dist(p, start) <= self.max_distance_m
        return True

    def path_inside(self, a: Point, b: Point, start: Point | None) -> bool:
        """The circle is convex, so its ends decide; the polygon may not be."""
        if self.rings and not path_inside(a, b, self.rings):
            return False
        return self.contains(a, start) and self.contains(b, start)


class KeepIn:
    """The area, the start point and the latch, for the supervisor (which holds the lock).

    Args:
        area: the area (inactive: no keep-in rule).
        mass_kg, drag_lin_n_s_m, drag_quad_n_s2_m2: surge mass (with added mass) and drag, for
            the coasting distance.
        accel_m_s2: the most forward acceleration (full thrust on both sides over ``mass_kg``).
        reaction_s: how long thrust goes on after the gate says zero (the thrusters' lag and a period).
    """

    def __init__(self, area: KeepInArea, *, mass_kg: float, drag_lin_n_s_m: float,
                 drag_quad_n_s2_m2: float, accel_m_s2: float = 0.0, reaction_s: float = 0.0) -> None:
        self.area = area
        self._drag = (mass_kg, drag_lin_n_s_m, drag_quad_n_s2_m2)
        self._accel_m_s2, self._reaction_s = accel_m_s2, reaction_s
        self.start_m: Point | None = None
        self.latched = False

    def stop_distance_m(self, u_m_s: float) -> float:
        """Where a boat at ``u_m_s`` stops if the gate says zero now: full thrust may still act for
        ``reaction_s`` (a worst case: at the end of it the boat is faster), then it coasts."""
        u = abs(u_m_s) + self._accel_m_s2 * self._reaction_s
        return u * self._reaction_s + coast_distance_m(u, *self._drag)

    def view(self, x_m: float | None, y_m: float | None, psi_rad: float, u_m_s: float,
             target_xy_m: Point | None) -> KeepInView | None:
        """This period's view; None when no area is set. The first known position is the start point."""
        known = (x_m is not None and y_m is not None and math.isfinite(x_m) and math.isfinite(y_m)
                 and math.isfinite(psi_rad) and math.isfinite(u_m_s))
        if known and self.start_m is None:
            assert x_m is not None and y_m is not None
            self.start_m = (x_m, y_m)
        if not self.area.active:
            return None
        if not known:
            return KeepInView(False, False, math.inf, None, self.latched, position_known=False)
        assert x_m is not None and y_m is not None
        a = self.area
        here = (x_m, y_m)
        stop = self.stop_distance_m(u_m_s)
        # a stopped boat cannot leave at zero thrust: the margin counts only under way (so one
        # stopped near the edge facing out may still turn back to a target inside)
        ahead = 0.0 if abs(u_m_s) <= STOP_SPEED_M_S else math.copysign(stop + a.margin_m, u_m_s)
        there = (x_m + ahead * math.cos(psi_rad), y_m + ahead * math.sin(psi_rad))
        target = None if target_xy_m is None else a.contains(target_xy_m, self.start_m)
        return KeepInView(a.contains(here, self.start_m), a.path_inside(here, there, self.start_m),
                          stop, target, self.latched)
