"""The frame-source protocol and the small base every source shares.

``read()`` returns the newest frame not returned before, or None when there is none *now*:
a file source (video, images) decodes its next frame and returns None at the end; a live source
(camera, sim) never waits and returns None until a new frame exists. ``ended`` tells the two
Nones apart. Iterating yields frames until the source ends or is closed.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Protocol, runtime_checkable

from usvdash.errors import ConfigError
from usvdash.types import CameraFrame, CameraIntrinsics


@runtime_checkable
class FrameSource(Protocol):
    """Where camera frames come from (simulator, file, folder, camera, RTSP)."""

    def read(self) -> CameraFrame | None: ...

    @property
    def ended(self) -> bool:
        """True once no more frames will come (a file's end, closed, device gone for good)."""
        ...

    def close(self) -> None: ...

    def __iter__(self) -> Iterator[CameraFrame]: ...


class SourceBase:
    """Iteration, context management and the ended/closed flags for concrete sources."""

    poll_s = 0.002  # how often iteration re-polls a live source with no new frame

    def __init__(self) -> None:
        self._closed = threading.Event()
        self._ended = False

    def read(self) -> CameraFrame | None:  # pragma: no cover - every source overrides it
        raise NotImplementedError

    def close(self) -> None:
        self._closed.set()

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    @property
    def ended(self) -> bool:
        """True once no more frames will come (end of file, closed, device gone for good)."""
        return self._ended or self.closed

    def __iter__(self) -> Iterator[CameraFrame]:
        while not self.closed:
            frame = self.read()
            if frame is not None:
                yield frame
            elif self.ended:
                return
            else:
                self._closed.wait(self.poll_s)

    def __enter__(self) -> SourceBase:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def intrinsics_for(
    width_px: int, height_px: int, hfov_deg: float, given: CameraIntrinsics | None
) -> CameraIntrinsics:
    """``given`` (calibrated) when set, else a centred pinhole from the HFOV.

    A calibration for another image size would give wrong bearings, so it is refused.
    """
    if given is None:
        return CameraIntrinsics.from_hfov(width_px, height_px, hfov_deg)
    if (given.width_px, given.height_px) != (width_px, height_px):
        raise ConfigError(
            f"source intrinsics are for {given.width_px}x{given.height_px} px but the frames are"
            f" {width_px}x{height_px} px; calibrate at the stream's resolution"
        )
    return given


def check_hfov(hfov_deg: float) -> float:
    """The HFOV used when no calibration is given; (1, 179) degrees."""
    if not (isinstance(hfov_deg, int | float) and 1.0 < hfov_deg < 179.0):
        raise ConfigError(f"source hfov_deg must be in (1, 179) degrees, got {hfov_deg!r}")
    return float(hfov_deg)
