"""The ROS 2 frame tree of an exported bag (REP 103 axes, REP 105 names) and its transforms.

usvdash's world frame is already ENU (x east, y north, z up; heading CCW from east) and its body
frame is already FLU (x forward, y left, z up), so REP 103 needs no axis swap, only names:

- ``map`` = usvdash's world frame; ``odom`` is ``map`` itself (a static identity: usvdash's
  position has no separate drift-free fix) and ``base_link`` the USV's body, moved by ``/odom``.
- ``camera_link`` sits ``sim.camera.mount_height_m`` above ``base_link`` with its axes;
  ``camera_optical_frame`` is REP 103's optical frame (z forward, x right, y down), the OpenCV
  axes the images and boxes are in (``usvdash.sim.camera``: ``x_c = -y_b, y_c = -z_b, z_c = x_b``).
- ``lidar_link``: the LiDAR, at the pose the recording gives its sweeps in.
- ``target``: the simulator's truth of the target boat, a child of ``map`` (simulator only).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

MAP = "map"
ODOM = "odom"
BASE_LINK = "base_link"
CAMERA_LINK = "camera_link"
CAMERA_OPTICAL = "camera_optical_frame"
LIDAR_LINK = "lidar_link"
TARGET = "target"

PARENTS: dict[str, str] = {ODOM: MAP, BASE_LINK: ODOM, CAMERA_LINK: BASE_LINK, CAMERA_OPTICAL: CAMERA_LINK,
                           LIDAR_LINK: BASE_LINK, TARGET: MAP}
"""Each frame's parent: the tree ``/tf`` and ``/tf_static`` describe together."""

BODY_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Columns: the optical frame's x, y, z axes in ``camera_link`` (x right = -y, y down = -z, z = x)."""


def quaternion_xyzw(psi_rad: float, pitch_rad: float = 0.0, roll_rad: float = 0.0) -> dict[str, float]:
    """``Rz(psi) Ry(pitch) Rx(roll)`` (usvdash's body-to-world rotation) as a ROS quaternion."""
    x, y, z, w = Rotation.from_euler("ZYX", [psi_rad, pitch_rad, roll_rad]).as_quat(canonical=True)
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def optical_quaternion_xyzw() -> dict[str, float]:
    """``camera_link`` -> ``camera_optical_frame``: (-0.5, 0.5, -0.5, 0.5)."""
    x, y, z, w = Rotation.from_matrix(BODY_FROM_OPTICAL).as_quat(canonical=True)
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def stamp(ns: int) -> dict[str, int]:
    """A ``builtin_interfaces/Time`` from Unix nanoseconds."""
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def transform(ns: int, parent: str, child: str, xyz: tuple[float, float, float],
              rotation: dict[str, float]) -> dict[str, Any]:
    """A ``geometry_msgs/TransformStamped``; ``child`` must hang under ``parent`` in ``PARENTS``."""
    assert PARENTS[child] == parent, (parent, child)
    return {"header": {"stamp": stamp(ns), "frame_id": parent}, "child_frame_id": child,
            "transform": {"translation": {"x": xyz[0], "y": xyz[1], "z": xyz[2]}, "rotation": rotation}}


IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def static_transforms(ns: int, *, camera_height_m: float,
                      lidar_xyz: tuple[float, float, float], lidar_rotation: dict[str, float]
                      ) -> list[dict[str, Any]]:
    """Everything that does not move: ``map -> odom``, the camera's and the LiDAR's mounts."""
    return [transform(ns, MAP, ODOM, (0.0, 0.0, 0.0), IDENTITY),
            transform(ns, BASE_LINK, CAMERA_LINK, (0.0, 0.0, camera_height_m), IDENTITY),
            transform(ns, CAMERA_LINK, CAMERA_OPTICAL, (0.0, 0.0, 0.0), optical_quaternion_xyzw()),
            transform(ns, BASE_LINK, LIDAR_LINK, lidar_xyz, lidar_rotation)]
