"""Pinhole camera on the rolling, pitching, heaving USV; boat meshes; ground-truth boxes.

Frames: world (x east, y north, z up); body (x forward, y left, z up), reached by
``R = Rz(psi) Ry(pitch) Rx(roll)`` (ZYX Euler); camera (OpenCV: x right, y down, z forward),
``x_c = -y_b, y_c = -z_b, z_c = x_b``. A point projects as ``u = fx x_c / z_c + cx``,
``v = fy y_c / z_c + cy``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvdash.sim.target import BoatLook
from usvdash.types import Box, CameraIntrinsics, Visibility

BODY_TO_CAM = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
MIN_DEPTH_M = 0.2
TOO_SMALL_PX = 4.0  # a box narrower or lower than this is "too_small" for a tracker


def rot_zyx(psi_rad: float, pitch_rad: float, roll_rad: float) -> np.ndarray:
    """Body-to-world rotation ``Rz(psi) Ry(pitch) Rx(roll)``."""
    cz, sz = math.cos(psi_rad), math.sin(psi_rad)
    cy, sy = math.cos(pitch_rad), math.sin(pitch_rad)
    cx, sx = math.cos(roll_rad), math.sin(roll_rad)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ ry @ rx


def intrinsic_matrix(k: CameraIntrinsics) -> np.ndarray:
    return np.array([[k.fx_px, 0.0, k.cx_px], [0.0, k.fy_px, k.cy_px], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraPose:
    """World-to-camera transform: ``p_c = R_cw (p_w - c_w)``."""

    r_cw: np.ndarray
    c_w: np.ndarray

    @classmethod
    def of_vehicle(cls, x_m: float, y_m: float, psi_rad: float, heave_m: float, roll_rad: float,
                   pitch_rad: float, mount_height_m: float) -> CameraPose:
        r_wb = rot_zyx(psi_rad, pitch_rad, roll_rad)
        centre = np.array([x_m, y_m, heave_m]) + r_wb @ np.array([0.0, 0.0, mount_height_m])
        return cls(BODY_TO_CAM @ r_wb.T, centre)


def project(points_w: np.ndarray, pose: CameraPose, k: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) and depths (N,) of world points (N, 3)."""
    pc = (points_w - pose.c_w) @ pose.r_cw.T
    z = pc[:, 2]
    safe = np.where(z > 1e-6, z, 1e-6)
    uv = np.stack([k.fx_px * pc[:, 0] / safe + k.cx_px, k.fy_px * pc[:, 1] / safe + k.cy_px], axis=1)
    return uv, z


@dataclass(frozen=True)
class BoatMesh:
    """Two convex solids (hull prism with a pointed bow, cabin box): vertices and faces."""

    hull: np.ndarray  # (10, 3) body coordinates
    cabin: np.ndarray  # (8, 3)
    hull_faces: tuple[tuple[int, ...], ...]
    cabin_faces: tuple[tuple[int, ...], ...]


def _prism(outline: list[tuple[float, float]], z0: float, z1: float, top_scale: float = 1.0
           ) -> tuple[np.ndarray, tuple[tuple[int, ...], ...]]:
    """A (tapered) prism over a convex outline: vertices and faces (sides, then the top)."""
    n = len(outline)
    pts = [(x, y, z0) for x, y in outline] + [(x * top_scale, y * top_scale, z1) for x, y in outline]
    faces = tuple((i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)) + (tuple(range(n, 2 * n)),)
    return np.array(pts), faces


def _buoy_mesh(look: BoatLook) -> BoatMesh:
    r = look.beam_m / 2
    ring = [(r * math.cos(a), r * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)]
    body, body_faces = _prism(ring, 0.0, look.freeboard_m, 0.55)
    mark, mark_faces = _prism([(0.3 * x, 0.3 * y) for x, y in ring[::2]], look.freeboard_m,
                              look.freeboard_m + look.cabin_height_m)
    return BoatMesh(body, mark, body_faces, mark_faces)


def _box_mesh(look: BoatLook) -> BoatMesh:
    hl, hb = look.length_m / 2, look.beam_m / 2
    body, faces = _prism([(-hl, -hb), (hl, -hb), (hl, hb), (-hl, hb)], 0.0, look.freeboard_m)
    return BoatMesh(body, np.empty((0, 3)), faces, ())


def boat_mesh(look: BoatLook) -> BoatMesh:
    if look.shape == "buoy":
        return _buoy_mesh(look)
    if look.shape == "box":
        return _box_mesh(look)
    half_l, half_b, f = look.length_m / 2, look.beam_m / 2, look.freeboard_m
    outline = [(-half_l, -half_b), (0.2 * half_l, -half_b), (half_l, 0.0), (0.2 * half_l, half_b), (-half_l, half_b)]
    bottom = [(x, y, 0.0) for x, y in outline]
    top = [(x, y, f) for x, y in outline]
    hull = np.array(bottom + top)
    n = len(outline)
    hull_faces = tuple((i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)) + (tuple(range(n, 2 * n)),)
    x0, x1, hb, z0, z1 = -0.55 * half_l, 0.05 * half_l, 0.62 * half_b, f, f + look.cabin_height_m
    cabin = np.array([(x, y, z) for z in (z0, z1) for x, y in ((x0, -hb), (x1, -hb), (x1, hb), (x0, hb))])
    cabin_faces = ((0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7), (4, 5, 6, 7))
    return BoatMesh(hull, cabin, hull_faces, cabin_faces)


def place(local: np.ndarray, x_m: float, y_m: float, psi_rad: float, z_m: float) -> np.ndarray:
    """Body points of a boat at ``(x, y, psi)`` floating at height ``z`` to world points."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    out = np.empty_like(local)
    out[:, 0] = x_m + c * local[:, 0] - s * local[:, 1]
    out[:, 1] = y_m + s * local[:, 0] + c * local[:, 1]
    out[:, 2] = z_m + local[:, 2]
    return out


def box_and_visibility(uv: np.ndarray, depth: np.ndarray, width_px: int, height_px: int
                       ) -> tuple[Box | None, Visibility, Box | None]:
    """Clipped ground-truth box, visibility state, and the unclipped box.

    ``out_of_view``: behind the camera or entirely outside the image; ``partly_out_of_view``:
    the box crosses the border; ``too_small``: under 4 px wide or high; else ``visible``.
    """
    if np.any(depth < MIN_DEPTH_M):
        return None, "out_of_view", None
    x0, y0 = float(uv[:, 0].min()), float(uv[:, 1].min())
    x1, y1 = float(uv[:, 0].max()), float(uv[:, 1].max())
    full = Box(x0, y0, x1 - x0, y1 - y0)
    cx0, cy0, cx1, cy1 = max(x0, 0.0), max(y0, 0.0), min(x1, float(width_px)), min(y1, float(height_px))
    if cx1 <= cx0 or cy1 <= cy0:
        return None, "out_of_view", full
    clipped = Box(cx0, cy0, cx1 - cx0, cy1 - cy0)
    if (cx0, cy0, cx1, cy1) != (x0, y0, x1, y1):
        return clipped, "partly_out_of_view", full
    if full.w < TOO_SMALL_PX or full.h < TOO_SMALL_PX:
        return clipped, "too_small", full
    return clipped, "visible", full
