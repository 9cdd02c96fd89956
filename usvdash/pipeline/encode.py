"""Video messages for the operator's page: ``uint32 LE n`` + ``n`` bytes of JSON metadata + JPEG.

The page draws the overlays (box, crosshair, error vector) from the metadata, so they always match
the frame they belong to, and the JPEG stays a plain camera image that any tool can save.
"""

from __future__ import annotations

import json
import struct
from typing import Any

import cv2
import numpy as np


def encode_video_message(image_bgr: np.ndarray, meta: dict[str, Any], jpeg_quality: int = 80) -> bytes:
    return pack_video_message(encode_jpeg(image_bgr, jpeg_quality), meta)


def encode_jpeg(image_bgr: np.ndarray, jpeg_quality: int = 80) -> bytes:
    ok, jpeg = cv2.imencode(".jpg", image_bgr, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return jpeg.tobytes()


def pack_video_message(jpeg: bytes, meta: dict[str, Any]) -> bytes:
    """A video message from JPEG bytes already encoded (the recorder's, so both keep the same)."""
    header = json.dumps(meta, separators=(",", ":")).encode()
    return struct.pack("<I", len(header)) + header + jpeg


def decode_video_message(message: bytes) -> tuple[dict[str, Any], bytes]:
    """The inverse of encode_video_message: ``(metadata, jpeg_bytes)``."""
    if len(message) < 4:
        raise ValueError(f"video message too short: {len(message)} bytes")
    (n,) = struct.unpack_from("<I", message)
    if 4 + n > len(message):
        raise ValueError(f"video message header length {n} exceeds the message ({len(message)} bytes)")
    return json.loads(message[4 : 4 + n]), message[4 + n :]
