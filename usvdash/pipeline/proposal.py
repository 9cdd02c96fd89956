"""A box around a clicked pixel: what a point click (QGC's TRACK_POINT, the page's click) tracks.

Inside a square window around the click (side ``2 * radius_px``), each pixel's colour distance
to the background of its own row (the window's left and right edge pixels of that row: sea or
sky, so a horizon across the window stays background) is thresholded at half Otsu's level (so a
boat's faint hull joins its cabin); the connected blob under the click, or the nearest one,
gives the box. With no blob (a click on open water) the window itself is the box, so the
tracker still starts somewhere.
"""

from __future__ import annotations

import cv2
import numpy as np

from usvdash.types import Box


def propose_box(image: np.ndarray, x_px: float, y_px: float, radius_px: float) -> Box:
    """The object's box around ``(x_px, y_px)`` in ``image`` (BGR), within ``radius_px``.

    Args:
        image: the frame the click was on.
        x_px, y_px: the clicked pixel.
        radius_px: half the side of the search window (at least 4 px).
    """
    h, w = image.shape[:2]
    r = max(4, int(round(radius_px)))
    cx, cy = int(round(min(max(x_px, 0), w - 1))), int(round(min(max(y_px, 0), h - 1)))
    x0, y0, x1, y1 = max(0, cx - r), max(0, cy - r), min(w, cx + r + 1), min(h, cy + r + 1)
    window = image[y0:y1, x0:x1].astype(np.float32)
    fallback = Box(float(x0), float(y0), float(x1 - x0), float(y1 - y0))
    if window.shape[0] < 3 or window.shape[1] < 3:
        return fallback
    left = window[:, :2].mean(axis=1, keepdims=True)  # per row: (rows, 1, 3)
    right = window[:, -2:].mean(axis=1, keepdims=True)
    distance = np.minimum(np.linalg.norm(window - left, axis=2), np.linalg.norm(window - right, axis=2))
    if float(distance.max()) < 10.0:  # nothing stands out of the background
        return fallback
    scaled = np.clip(distance * (255.0 / float(distance.max())), 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    # Otsu splits the boat's most distinct part (a cabin) from the rest; half of its level keeps
    # the fainter hull too, above a floor that keeps the sea's own ripples out.
    level = max(0.5 * otsu, 12.0 * 255.0 / float(distance.max()))
    mask: np.ndarray = np.where(scaled > level, 255, 0).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return fallback
    px, py = cx - x0, cy - y0
    label = int(labels[py, px])
    if label == 0:  # the click missed the blob by a little: take the nearest one
        d2 = ((centroids[1:, 0] - px) ** 2 + (centroids[1:, 1] - py) ** 2)
        label = 1 + int(np.argmin(d2))
    bx, by, bw, bh = (int(v) for v in stats[label, :4])
    return Box(float(x0 + bx), float(y0 + by), float(bw), float(bh))
