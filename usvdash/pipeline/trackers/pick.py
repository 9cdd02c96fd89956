"""Does anything stand out under the operator's pick? A pick on open water must not read as a track.

The calibrated score (``calibration.py``) is relative to the track's own first second, so it cannot
tell a pick on the boat from a pick beside it: NanoTrack's raw score is 0.98-0.99 on either, and any
tracker keeps locking onto the water it was given. What does tell them apart is the picture: a boat
differs in colour from the sea around it, a patch of sea does not. ``pick_contrast`` measures that
as the 99th percentile, over the box's pixels, of their CIE Lab distance from the mean of a ring
around the box, in units of the ring's own spread (per channel, floored at ``SPREAD_FLOOR``): the
top 1 % of a loose box round a small boat is still on the boat.

Measured on the simulator's presets (calm, rough, storm, fog) and the shared real sequences: sea
30+ px beside the boat scores 1.1-2.3 in the simulator; boats 3.3-13 with a tight box, 3.1-13 with
one twice the boat's size (a box three times its size in a storm: 1.7-1.9). Real boats score 3.6-8.9
(2.6-6.7 twice the size); real water beside them 0.8-2.9 (up to 3.9 on a wake: not caught). Under
``MIN_PICK_CONTRAST`` the track's calibrated score is capped at ``NOT_A_TARGET_SCORE`` (``Calibrated``):
under the page's "doubtful" (0.35), above the loss detector's 0.1, so the operator sees an amber
box (and, armed, the alarm) and picks again. A grey, low-contrast target (OTB's Crossing, 1.9-2.3)
is capped too: the safe side for a number an operator arms on.
"""

from __future__ import annotations

import cv2
import numpy as np

from usvdash.types import Box

MIN_PICK_CONTRAST = 2.6
"""Below this the pick does not stand out from its surroundings (module docstring has the figures)."""
NOT_A_TARGET_SCORE = 0.2
"""The most a track picked on nothing may report: a chosen bound, not a fitted probability."""
RING_FRACTION = 0.5
"""The ring around the box: this fraction of its width and height on each side (at least 4 px)."""
PERCENTILE = 99.0
"""Of the box's pixels: a loose box round a small boat still has its top 1 % on the boat."""
SPREAD_FLOOR = 2.0
"""Lab units: a flat, noiseless sea does not make every small difference look like a target."""


def pick_contrast(frame: np.ndarray, box: Box) -> float:
    """How far the box's pixels stand out from a ring around it (99th percentile, in ring spreads);
    ``inf`` when there is no ring to compare with (the box fills the frame)."""
    height_px, width_px = frame.shape[:2]
    x0, y0 = int(max(box.x, 0)), int(max(box.y, 0))
    x1, y1 = int(min(box.x + box.w, width_px)), int(min(box.y + box.h, height_px))
    if x1 <= x0 or y1 <= y0:
        return 0.0
    pad_x, pad_y = max(int(RING_FRACTION * box.w), 4), max(int(RING_FRACTION * box.h), 4)
    rx0, ry0 = max(x0 - pad_x, 0), max(y0 - pad_y, 0)
    rx1, ry1 = min(x1 + pad_x, width_px), min(y1 + pad_y, height_px)
    patch = frame[ry0:ry1, rx0:rx1]
    if patch.ndim == 2 or patch.shape[2] == 1:
        patch = cv2.cvtColor(patch, cv2.COLOR_GRAY2BGR)
    lab = cv2.cvtColor(np.ascontiguousarray(patch), cv2.COLOR_BGR2LAB).astype(np.float32)
    inside = np.zeros(lab.shape[:2], bool)
    inside[y0 - ry0:y1 - ry0, x0 - rx0:x1 - rx0] = True
    ring = lab[~inside]
    if len(ring) < 16:
        return float("inf")
    spread = ring.std(axis=0) + SPREAD_FLOOR
    distance = np.sqrt((((lab[inside] - ring.mean(axis=0)) / spread) ** 2).sum(axis=1))
    return float(np.percentile(distance, PERCENTILE))


def looks_like_a_target(frame: np.ndarray, box: Box) -> bool:
    """Whether the pick stands out from the water around it (``MIN_PICK_CONTRAST``)."""
    return pick_contrast(frame, box) >= MIN_PICK_CONTRAST
