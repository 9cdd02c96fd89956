"""What the MAVLink camera says about a video stream (VIDEO_STREAM_INFORMATION's fields).

Kept apart from the encoder so the camera component needs neither PyAV nor a socket.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol


@dataclass(frozen=True)
class VideoAdvert:
    """One stream as a ground station should play it.

    ``uri`` is what QGroundControl opens: for RTP/UDP the address it listens on
    ("udp://0.0.0.0:5600"), for RTSP the server's URL.
    """

    uri: str
    kind: Literal["rtpudp", "rtsp"]
    width_px: int
    height_px: int
    framerate_hz: float
    bitrate_bps: int
    hfov_deg: float
    running: bool
    name: str = "usvdash tracker view"
    stream_id: int = 1


class VideoAdvertiser(Protocol):
    """Anything that can describe its stream now (``usvdash.video.stream.RtpVideoStream``)."""

    def advert(self) -> VideoAdvert: ...
