"""The navigation plug point: where the boat's attitude, speed, position and ranges come from.

A ``NavSource`` answers ``read(now_s)`` with its latest ``NavState`` and never blocks: a live
source (an autopilot link, an IMU driver) returns what it last received, with each group's age
against ``now_s`` (the world backend's clock); a scripted or replayed source returns the sample due
at ``now_s``. The supervisor reads the ages and ``fault``: it does not trust a silent sensor.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from usvdash.types import NavState


@runtime_checkable
class NavSource(Protocol):
    """Latest navigation state; ``close()`` is safe at any time, repeatedly."""

    def read(self, now_s: float) -> NavState: ...

    def close(self) -> None: ...
