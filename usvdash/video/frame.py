"""The frame the tracker saw, as the loop publishes it for the video encoders (no encoding here).

The loop only stores a reference on the bus (``FRAME_TOPIC``): the array is never written again
after publishing (every source returns a new image per read), so an encoder thread may read it
while the loop goes on, and a slow encoder skips frames instead of delaying the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FRAME_TOPIC = "camera_frame"


@dataclass(frozen=True, eq=False)
class TrackerFrame:
    """One camera frame, uncropped, in the tracker's pixels (box coordinates refer to it)."""

    seq: int
    t_wall_s: float
    """Wall time (Unix seconds) the frame was read; the RTP timestamp follows it."""
    image_bgr: np.ndarray
