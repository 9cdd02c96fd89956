"""Camera calibration files: intrinsics with distortion, checked against the frames' size."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from usvdash.errors import ConfigError
from usvdash.pipeline.calibration import load_calibration
from usvdash.pipeline.guidance import pixel_bearing
from usvdash.pipeline.sources.base import intrinsics_for

CAL = """camera_matrix: [[500.0, 0, 330.0], [0, 505.0, 235.0], [0, 0, 1]]
dist_coeffs: [-0.3, 0.1, 0.0, 0.0, 0.0]
image_size: [640, 480]
"""


def test_a_calibration_gives_intrinsics_and_undistorted_bearings(tmp_path: Path) -> None:
    path = tmp_path / "cam.yaml"
    path.write_text(CAL)
    k = load_calibration(path)
    assert (k.width_px, k.height_px, k.fx_px, k.fy_px, k.cx_px, k.cy_px) == (640, 480, 500, 505, 330, 235)
    x, y = 600.0, 235.0  # far right on the principal row: barrel distortion pulls it in
    ideal = pixel_bearing(x, y, k.__class__(640, 480, 500, 505, 330, 235))
    m = np.array([[500, 0, 330], [0, 505, 235], [0, 0, 1]], float)
    u, _ = cv2.undistortPoints(np.array([[[x, y]]]), m, np.array(k.dist_coeffs))[0, 0]
    assert pixel_bearing(x, y, k) == pytest.approx(math.atan2(-u, 1.0), abs=1e-9)
    assert abs(pixel_bearing(x, y, k)) > abs(ideal)  # the true ray lies further out


def test_bad_calibrations_name_the_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("camera_matrix: [[1, 0], [0, 1]]\nimage_size: [640, 480]\n")
    with pytest.raises(ConfigError, match="3 x 3"):
        load_calibration(path)
    path.write_text("dist_coeffs: []\n")
    with pytest.raises(ConfigError, match="missing field 'camera_matrix'"):
        load_calibration(path)
    with pytest.raises(ConfigError, match="not found"):
        load_calibration(tmp_path / "none.yaml")


def test_a_calibration_for_another_size_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "cam.yaml"
    path.write_text(CAL)
    with pytest.raises(ConfigError, match="640x480 px but the frames are 320x240"):
        intrinsics_for(320, 240, 60.0, load_calibration(path))
