"""The video at each level of the ladder, encoded once per frame and level, shared by all viewers.

Level 0 is the loop's own message, passed on as it is. Another level is made on the first
request for it after a new frame: the JPEG is decoded at the level's size (libjpeg's scaled
decode: 1/2 or 1/4 costs less than a full decode), re-encoded at the level's quality in a worker
thread, and kept until the next frame, so any number of viewers at one level cost one encode.
The metadata stays that of the frame (``width``/``height`` are the frame's, so overlays still
line up: the page draws the picture scaled to them) plus ``level``.
"""

from __future__ import annotations

import asyncio
import json
import struct
from typing import Any

import cv2
import numpy as np

from usvdash.api.video.flow import LEVELS
from usvdash.pipeline.encode import decode_video_message

_REDUCED = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4}


def frame_meta(message: bytes) -> dict[str, Any]:
    (n,) = struct.unpack_from("<I", message)
    return json.loads(message[4 : 4 + n])


def _encode_level(message: bytes, level: int) -> bytes:
    spec = LEVELS[level]
    meta, jpeg = decode_video_message(message)
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), _REDUCED[spec.reduce])
    if image is None:
        raise ValueError("the loop's JPEG could not be decoded")
    ok, out = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(spec.quality or 80)])
    if not ok:
        raise ValueError("JPEG encoding failed")
    header = json.dumps({**meta, "level": level}, separators=(",", ":")).encode()
    return struct.pack("<I", len(header)) + header + out.tobytes()


class VideoLadder:
    """Per level, the newest frame's encoding; ``encodes`` counts the work done (for tests)."""

    def __init__(self) -> None:
        self._cache: dict[int, tuple[int, asyncio.Future[bytes]]] = {}
        self._meta: tuple[bytes | None, dict[str, Any]] = (None, {})
        self.encodes = [0] * len(LEVELS)
        self.sizes = [0] * len(LEVELS)  # bytes of the newest encoding per level

    def meta(self, message: bytes) -> dict[str, Any]:
        """The frame's metadata, parsed once per frame however many viewers ask."""
        cached, meta = self._meta
        if cached is not message:
            meta = frame_meta(message)
            self._meta = (message, meta)
        return meta

    async def get(self, message: bytes, seq: int, level: int) -> bytes:
        """``message`` (the loop's frame ``seq``) at ``level``; concurrent callers share one encode."""
        if level == 0:
            self.sizes[0] = len(message)
            return message
        cached = self._cache.get(level)
        if cached is not None and cached[0] >= seq:
            return await asyncio.shield(cached[1])
        future: asyncio.Future[bytes] = asyncio.get_running_loop().create_future()
        self._cache[level] = (seq, future)
        try:
            data = await asyncio.to_thread(_encode_level, message, level)
        except Exception as exc:
            future.set_exception(exc)
            future.exception()  # retrieved: no "never retrieved" warning when nobody else waits
            raise
        future.set_result(data)
        self.encodes[level] += 1
        self.sizes[level] = len(data)
        return data
