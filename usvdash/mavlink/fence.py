"""The autopilot's own geofence, read over MAVLink so the chart can show it (never enforced here).

ArduPilot keeps its fence in two places (REFERENCE.md 6; ardupilot.org "Geofencing"):

- parameters: ``FENCE_ENABLE`` (0/1), ``FENCE_TYPE`` (bits: 1 max altitude, 2 circle round home,
  4 polygons, 8 min altitude) and ``FENCE_RADIUS`` (m), read with ``PARAM_REQUEST_READ``;
- the fence "mission" (``MAV_MISSION_TYPE_FENCE``), downloaded with the mission protocol:
  ``MISSION_REQUEST_LIST`` -> ``MISSION_COUNT`` -> ``MISSION_REQUEST_INT`` per item ->
  ``MISSION_ITEM_INT`` -> ``MISSION_ACK``. Items are polygon vertices
  (``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION``/``_EXCLUSION``, ``param1`` = the polygon's
  vertex count, consecutive items), circles (``MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION``/``_EXCLUSION``,
  ``param1`` = radius m) and a return point; ``x``/``y`` are latitude/longitude in 1e-7 deg.

The circle of ``FENCE_RADIUS`` is centred on home (``HOME_POSITION``), placed when home is known.
``FenceReader`` reads once per connection on its own thread (a slow or silent autopilot never
delays the stream requests) and again every ``refresh_s``; a failed read is retried.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import queue
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from usvdash.mavlink.link import MavlinkLink, Message, param_id
from usvdash.mavlink.origin import valid_latlon

log = logging.getLogger(__name__)

MISSION_TYPE_FENCE = 1
CMD_POLYGON_INCLUSION, CMD_POLYGON_EXCLUSION = 5001, 5002
CMD_CIRCLE_INCLUSION, CMD_CIRCLE_EXCLUSION = 5003, 5004
FENCE_TYPE_CIRCLE, FENCE_TYPE_POLYGON = 2, 4
PARAMS = ("FENCE_ENABLE", "FENCE_TYPE", "FENCE_RADIUS")
LatLon = tuple[float, float]


class FenceReadError(TimeoutError):
    """The autopilot did not answer a fence request (after the retries)."""


@dataclass(frozen=True)
class FenceCircle:
    lat_deg: float
    lon_deg: float
    radius_m: float
    inclusion: bool


@dataclass(frozen=True)
class AutopilotFence:
    """The fence as the autopilot reported it; vertices ``(lat, lon)`` in degrees."""

    enabled: bool
    fence_type: int
    inclusions_deg: tuple[tuple[LatLon, ...], ...] = ()
    exclusions_deg: tuple[tuple[LatLon, ...], ...] = ()
    circles: tuple[FenceCircle, ...] = ()
    home_radius_m: float | None = None
    """``FENCE_RADIUS`` when ``FENCE_TYPE`` has the circle bit; placed on home by ``with_home``."""

    def with_home(self, home: LatLon | None) -> AutopilotFence:
        """The circle round home added (when there is one and home is known)."""
        if self.home_radius_m is None or home is None:
            return self
        return replace(self, circles=(*self.circles, FenceCircle(home[0], home[1], self.home_radius_m, True)))


@dataclass(frozen=True)
class FenceItem:
    """One ``MISSION_ITEM_INT`` of the fence mission."""

    command: int
    param1: float
    lat_deg: float
    lon_deg: float


def fence_from(items: Sequence[FenceItem], *, enable: float, fence_type: float, radius_m: float) -> AutopilotFence:
    """The fence from its parameters and its mission items (polygons only with the polygon bit).

    Raises:
        ValueError: a polygon's vertex count that disagrees with its items, or a bad position.
    """
    kind = int(fence_type)
    inclusions: list[tuple[LatLon, ...]] = []
    exclusions: list[tuple[LatLon, ...]] = []
    circles: list[FenceCircle] = []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (CMD_POLYGON_INCLUSION, CMD_POLYGON_EXCLUSION):
            n = int(it.param1)
            ring = items[i:i + n]
            if n < 3 or len(ring) < n or any(r.command != it.command for r in ring):
                raise ValueError(f"fence item {i}: a polygon of {n} vertices, but the items say otherwise")
            vertices = tuple((r.lat_deg, r.lon_deg) for r in ring)
            if not all(valid_latlon(*v) for v in vertices):
                raise ValueError(f"fence item {i}: a vertex off the globe in {vertices}")
            (inclusions if it.command == CMD_POLYGON_INCLUSION else exclusions).append(vertices)
            i += n
            continue
        if it.command in (CMD_CIRCLE_INCLUSION, CMD_CIRCLE_EXCLUSION):
            if not (valid_latlon(it.lat_deg, it.lon_deg) and it.param1 > 0):
                raise ValueError(f"fence item {i}: a circle at ({it.lat_deg}, {it.lon_deg}) of radius {it.param1}")
            circles.append(FenceCircle(it.lat_deg, it.lon_deg, float(it.param1), it.command == CMD_CIRCLE_INCLUSION))
        i += 1  # the return point and anything else: not a boundary
    polygons = bool(kind & FENCE_TYPE_POLYGON)
    return AutopilotFence(
        enabled=enable >= 0.5, fence_type=kind,
        inclusions_deg=tuple(inclusions) if polygons else (),
        exclusions_deg=tuple(exclusions) if polygons else (),
        circles=tuple(circles) if polygons else (),
        home_radius_m=float(radius_m) if kind & FENCE_TYPE_CIRCLE and radius_m > 0 else None,
    )


class FenceReader:
    """Reads the autopilot's fence on its own thread; ``fence()`` is the newest read (or None).

    Args:
        link: the autopilot's link (shared with navigation).
        timeout_s: wait this long for each answer, then ask again (three times).
        retry_s: after a failed read, try again this much later.
        refresh_s: read again this often (someone may change the fence from another station).
    """

    def __init__(self, link: MavlinkLink, *, timeout_s: float = 0.5, retry_s: float = 5.0,
                 refresh_s: float = 60.0) -> None:
        self.link = link
        self.timeout_s, self.retry_s, self.refresh_s = timeout_s, retry_s, refresh_s
        self.error: str | None = None
        self._fence: AutopilotFence | None = None
        self._inbox: queue.Queue[Message] = queue.Queue(maxsize=1000)
        self._stop = threading.Event()
        link.add_listener(self._on_message)
        self._thread = threading.Thread(target=self._run, name="mavlink-fence", daemon=True)
        self._thread.start()

    def fence(self) -> AutopilotFence | None:
        """The fence with its home circle placed where home now is; None before the first read."""
        got = self._fence
        if got is None:
            return None
        home = self.link.latest("HOME_POSITION")
        where = (home[0].latitude * 1e-7, home[0].longitude * 1e-7) if home else None
        return got.with_home(where if where and valid_latlon(*where) else None)

    def close(self) -> None:
        self._stop.set()
        self.link.remove_listener(self._on_message)
        self._thread.join(timeout=2.0)

    # ------------------------------------------------------------------ the protocol
    def read(self) -> AutopilotFence:
        """One read: the three parameters, then the fence mission.

        Raises:
            FenceReadError: no answer to a request after three tries.
            ValueError: the items do not make a fence.
        """
        values = {name: self._param(name) for name in PARAMS}
        mav = self.link.mavlink
        ts, tc = self.link.target
        count = self._ask(lambda: self.link.send("mission_request_list", ts, tc, MISSION_TYPE_FENCE),
                          lambda m: m.get_type() == "MISSION_COUNT"
                          and getattr(m, "mission_type", 0) == MISSION_TYPE_FENCE, "MISSION_COUNT")
        items: list[FenceItem] = []
        for seq in range(int(count.count)):
            it = self._ask(functools.partial(self.link.send, "mission_request_int", ts, tc, seq, MISSION_TYPE_FENCE),
                           functools.partial(_is_item, seq), f"MISSION_ITEM_INT {seq}")
            items.append(FenceItem(int(it.command), float(it.param1), it.x * 1e-7, it.y * 1e-7))
        self.link.send("mission_ack", ts, tc, mav.MAV_MISSION_ACCEPTED, MISSION_TYPE_FENCE)
        return fence_from(items, enable=values["FENCE_ENABLE"], fence_type=values["FENCE_TYPE"],
                          radius_m=values["FENCE_RADIUS"])

    def _param(self, name: str) -> float:
        ts, tc = self.link.target
        msg = self._ask(lambda: self.link.send("param_request_read", ts, tc, name.encode(), -1),
                        lambda m: m.get_type() == "PARAM_VALUE" and param_id(m) == name, name)
        return float(msg.param_value)

    def _ask(self, send: Callable[[], None], match: Callable[[Any], bool], what: str) -> Any:
        for _ in range(3):
            send()
            deadline = self.timeout_s
            while deadline > 0 and not self._stop.is_set():
                try:
                    msg = self._inbox.get(timeout=min(deadline, 0.1))
                except queue.Empty:
                    deadline -= 0.1
                    continue
                if match(msg):
                    return msg
        raise FenceReadError(f"the autopilot did not answer for {what} (3 tries of {self.timeout_s:g} s)")

    def _on_message(self, msg: Message) -> None:
        if msg.get_type() in ("PARAM_VALUE", "MISSION_COUNT", "MISSION_ITEM_INT"):
            with contextlib.suppress(queue.Full):  # nobody is reading: dropped, the next read asks again
                self._inbox.put_nowait(msg)

    def _run(self) -> None:
        generation = -1
        while not self._stop.is_set():
            if not self.link.connected or self.link.latest("HEARTBEAT") is None:
                self._stop.wait(0.5)
                continue
            generation = self.link.generation
            while not self._inbox.empty():
                self._inbox.get_nowait()
            try:
                self._fence, self.error = self.read(), None
                wait_s = self.refresh_s
            except (FenceReadError, ValueError) as exc:
                self.error = str(exc)
                log.info("autopilot fence not read: %s", exc)
                wait_s = self.retry_s
            waited = 0.0
            while waited < wait_s and not self._stop.is_set() and self.link.generation == generation:
                self._stop.wait(0.5)
                waited += 0.5


def _is_item(seq: int, msg: Any) -> bool:
    return bool(msg.get_type() == "MISSION_ITEM_INT" and msg.seq == seq
                and getattr(msg, "mission_type", 0) == MISSION_TYPE_FENCE)
