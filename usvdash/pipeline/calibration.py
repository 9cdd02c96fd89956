"""A camera calibration file: the camera matrix, distortion and image size of a real camera.

YAML or JSON with ``camera_matrix`` (3 x 3, pixels), ``dist_coeffs`` (OpenCV's order: k1, k2,
p1, p2[, k3, ...]) and ``image_size`` ([width, height] in pixels), the fields OpenCV's
``calibrateCamera`` gives. The size must match the stream's frames (``intrinsics_for`` checks).
"""

from __future__ import annotations

import math
from pathlib import Path

import yaml

from usvdash.errors import ConfigError
from usvdash.types import CameraIntrinsics


def load_calibration(path: Path) -> CameraIntrinsics:
    """Intrinsics (with distortion) from a calibration file; errors name the field."""
    if not path.is_file():
        raise ConfigError(f"pipeline.calibration: file '{path}' not found")
    data = yaml.safe_load(path.read_text())  # JSON is YAML too
    if not isinstance(data, dict):
        raise ConfigError(f"pipeline.calibration: '{path}' must hold a mapping")
    where = f"pipeline.calibration ({path.name})"
    try:
        k = [[float(v) for v in row] for row in data["camera_matrix"]]
        w, h = (int(v) for v in data["image_size"])
        dist = tuple(float(v) for v in data.get("dist_coeffs", []) or [])
    except KeyError as exc:
        raise ConfigError(f"{where}: missing field {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if len(k) != 3 or any(len(row) != 3 for row in k):
        raise ConfigError(f"{where}: camera_matrix must be 3 x 3")
    fx, fy, cx, cy = k[0][0], k[1][1], k[0][2], k[1][2]
    if not all(math.isfinite(v) for v in (fx, fy, cx, cy, *dist)) or fx <= 0 or fy <= 0:
        raise ConfigError(f"{where}: camera_matrix needs finite fx, fy > 0, got {fx}, {fy}")
    if w <= 0 or h <= 0:
        raise ConfigError(f"{where}: image_size must be positive, got {w} x {h}")
    if len(dist) not in (0, 4, 5, 8, 12, 14):
        raise ConfigError(f"{where}: dist_coeffs must have 4, 5, 8, 12 or 14 values, got {len(dist)}")
    return CameraIntrinsics(w, h, fx, fy, cx, cy, dist)
