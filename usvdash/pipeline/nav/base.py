"""The navigation plug point: where the boat's attitude, speed, position and ranges come from.

A ``NavSource`` answers ``read(now_s)`` with its latest ``NavState`` and never blocks: a live
source (an autopilot link, an IMU driver) returns what it last received, with each group's age
against ``now_s`` (the world backend's clock); a scripted or replayed source returns the sample due
at ``now_s``. The supervisor reads the ages and ``fault``: it does not trust a silent sensor.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

from usvdash.types import NavState

if TYPE_CHECKING:
    from usvdash.mavlink.fence import AutopilotFence


@runtime_checkable
class NavSource(Protocol):
    """Latest navigation state; ``close()`` is safe at any time, repeatedly."""

    def read(self, now_s: float) -> NavState: ...

    def close(self) -> None: ...


@runtime_checkable
class GeoReferenced(Protocol):
    """A source that knows where its local frame lies on the globe (an autopilot): the chart draws
    in latitude and longitude with it, and shows the autopilot's own fence."""

    def latlon_deg(self) -> tuple[float, float] | None:
        """The newest position fix ``(lat, lon)`` in degrees; None without a fresh fix."""
        ...

    def datum_latlon_deg(self) -> tuple[float, float] | None:
        """Where the local frame's origin (``x_m = y_m = 0``) is; None while unknown."""
        ...

    def fence(self) -> AutopilotFence | None:
        """The autopilot's own geofence; None before it was read."""
        ...
