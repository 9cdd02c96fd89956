"""The fake autopilot's geofence, served as ArduPilot serves it (``usvdash.mavlink.fence`` reads it).

``FENCE_ENABLE``, ``FENCE_TYPE`` and ``FENCE_RADIUS`` answer ``PARAM_REQUEST_READ`` with
``PARAM_VALUE``; the fence mission (``MAV_MISSION_TYPE_FENCE``) answers ``MISSION_REQUEST_LIST``
with ``MISSION_COUNT`` and each ``MISSION_REQUEST_INT`` with its ``MISSION_ITEM_INT``. Another
mission type gets a count of 0. Without a fence, ``FENCE_ENABLE`` is 0 and the mission empty.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from usvdash.mavlink import frames
from usvdash.mavlink.fence import CMD_POLYGON_INCLUSION, FENCE_TYPE_CIRCLE, FENCE_TYPE_POLYGON, MISSION_TYPE_FENCE

MAV_PARAM_TYPE_REAL32 = 9
MAV_FRAME_GLOBAL = 0


@dataclass(frozen=True)
class FakeFence:
    """A circle of ``radius_m`` round home and/or a square of half-side ``box_half_m`` round the
    origin (local metres, turned into latitude/longitude round ``origin_latlon``)."""

    radius_m: float = 0.0
    box_half_m: float = 0.0

    @property
    def fence_type(self) -> int:
        return (FENCE_TYPE_CIRCLE if self.radius_m > 0 else 0) | (FENCE_TYPE_POLYGON if self.box_half_m > 0 else 0)

    def params(self) -> dict[str, float]:
        return {"FENCE_ENABLE": 1.0 if self.fence_type else 0.0, "FENCE_TYPE": float(self.fence_type),
                "FENCE_RADIUS": float(self.radius_m or 300.0)}

    def vertices(self, origin_latlon: tuple[float, float]) -> list[tuple[float, float]]:
        h = self.box_half_m
        if h <= 0:
            return []
        return [frames.local_enu_to_latlon(x, y, *origin_latlon) for x, y in ((-h, -h), (h, -h), (h, h), (-h, h))]


def answer(fence: FakeFence | None, origin_latlon: tuple[float, float], msg: Any,
           send: Callable[..., None], source: tuple[int, int]) -> bool:
    """Answer ``msg`` if it is a fence request (``send(name, *args)``); False when it is not one."""
    f = fence or FakeFence()
    kind = msg.get_type()
    if kind == "PARAM_REQUEST_READ":
        params = f.params()
        name = (msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)).rstrip("\x00")
        if name in params:
            send("param_value", name.encode(), params[name], MAV_PARAM_TYPE_REAL32, len(params),
                 list(params).index(name))
        return True
    if kind == "MISSION_REQUEST_LIST":
        ours = getattr(msg, "mission_type", 0) == MISSION_TYPE_FENCE
        send("mission_count", *source, len(f.vertices(origin_latlon)) if ours else 0, msg.mission_type)
        return True
    if kind == "MISSION_REQUEST_INT" and getattr(msg, "mission_type", 0) == MISSION_TYPE_FENCE:
        vertices = f.vertices(origin_latlon)
        if 0 <= msg.seq < len(vertices):
            lat, lon = vertices[msg.seq]
            send("mission_item_int", *source, msg.seq, MAV_FRAME_GLOBAL, CMD_POLYGON_INCLUSION, 0, 0,
                 float(len(vertices)), 0.0, 0.0, 0.0, int(round(lat * 1e7)), int(round(lon * 1e7)), 0.0,
                 MISSION_TYPE_FENCE)
        return True
    return kind == "MISSION_ACK"
