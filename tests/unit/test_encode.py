"""Video messages: metadata + JPEG round-trip, and clear errors for truncated input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from usvdash.pipeline.encode import decode_video_message, encode_video_message


def test_round_trip_keeps_metadata_and_image() -> None:
    image = np.zeros((48, 64, 3), np.uint8)
    image[10:20, 30:40] = (0, 0, 255)
    meta = {"seq": 3, "box": [30.0, 10.0, 10.0, 10.0], "range_m": None}
    decoded_meta, jpeg = decode_video_message(encode_video_message(image, meta, 90))
    assert decoded_meta == meta
    back = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert back is not None
    assert back.shape == image.shape and back[15, 35, 2] > 200 and back[40, 5].max() < 30


def test_truncated_messages_are_refused() -> None:
    with pytest.raises(ValueError, match="too short"):
        decode_video_message(b"\x01")
    with pytest.raises(ValueError, match="exceeds"):
        decode_video_message(b"\xff\x00\x00\x00{}")
