"""Drawing boats into a camera image: shaded convex faces, cabin windows, hiding by wave crests.

Hull and cabin are convex solids, so back-face culling alone gives a correct picture (no
depth sort inside a boat); boats are drawn far to near. Colours are hazed at the boat's range
(``J t + A (1 - t)``). Faces are filled at 1/16-pixel precision without anti-aliasing (its
fringe reaches ~1.1 px past the edge), so every drawn pixel's centre lies inside the projected
boat and the pixels stay within the ground-truth box (tested to 1 px).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from usvdash.sim import camera as cam
from usvdash.sim.visibility import VisibilitySpec, attenuate_colour
from usvdash.types import Box, CameraIntrinsics, Visibility

if TYPE_CHECKING:
    from usvdash.sim.target import Boat
    from usvdash.sim.world import World

WINDOW_BGR = np.array([45.0, 40.0, 35.0], np.float32)


def _face_normals(solid: np.ndarray, faces: tuple[tuple[int, ...], ...]) -> list[tuple[float, float, float]]:
    """Outward unit normals in the boat's own frame."""
    if not faces:
        return []
    centre = solid.mean(axis=0)
    out = []
    for face in faces:
        p = solid[list(face)]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        if np.dot(n, p.mean(axis=0) - centre) < 0:
            n = -n
        n = n / np.linalg.norm(n)
        out.append((float(n[0]), float(n[1]), float(n[2])))
    return out


class BoatPainter:
    """Draws boats for one camera; returns the target's box, visibility and visible fraction."""

    def __init__(self, k: CameraIntrinsics, sun_w: np.ndarray) -> None:
        self.k, self.sun_w = k, sun_w
        self._normals: dict[int, tuple[list, list]] = {}

    def draw(self, img: np.ndarray, world: World, boat: Boat, pose: cam.CameraPose,
             spec: VisibilitySpec, vis_m: float) -> tuple[Box | None, Visibility, float]:
        k = self.k
        mesh, hull, cabin = world.boat_points(boat)
        pts = np.vstack([hull, cabin])
        uv, depth = cam.project(pts, pose, k)
        box, vis, full = cam.box_and_visibility(uv, depth, k.width_px, k.height_px)
        if box is None or full is None:
            return box, vis, 0.0
        rng_m = float(np.linalg.norm(pts.mean(axis=0) - pose.c_w))
        rx0, ry0 = max(0, int(math.floor(full.x)) - 2), max(0, int(math.floor(full.y)) - 2)
        rx1 = min(k.width_px, int(math.ceil(full.x + full.w)) + 3)
        ry1 = min(k.height_px, int(math.ceil(full.y + full.h)) + 3)
        before = img[ry0:ry1, rx0:rx1].copy()
        mask = np.zeros((ry1 - ry0, rx1 - rx0), np.uint8)
        key = id(boat.look)
        if key not in self._normals:
            self._normals[key] = (_face_normals(mesh.hull, mesh.hull_faces),
                                  _face_normals(mesh.cabin, mesh.cabin_faces))
        hull_n, cabin_n = self._normals[key]
        c, s = math.cos(boat.psi_rad), math.sin(boat.psi_rad)
        cx, cy, cz = (float(v) for v in pose.c_w)
        sx, sy, sz = (float(v) for v in self.sun_w)
        wcol = attenuate_colour(WINDOW_BGR, spec, vis_m, rng_m)
        for solid, faces, normals, colour, off in ((hull, mesh.hull_faces, hull_n, boat.look.hull_bgr, 0),
                                                   (cabin, mesh.cabin_faces, cabin_n, boat.look.cabin_bgr, len(hull))):
            base = np.asarray(colour, np.float32)
            for face, (nx, ny, nz) in zip(faces, normals, strict=True):
                wx, wy = c * nx - s * ny, s * nx + c * ny
                p0 = solid[face[0]]
                if wx * (cx - p0[0]) + wy * (cy - p0[1]) + nz * (cz - p0[2]) <= 0:
                    continue  # back face
                shade = 0.6 + 0.4 * max(0.0, wx * sx + wy * sy + nz * sz) + (0.08 if nz > 0.9 else 0.0)
                col = attenuate_colour(np.minimum(base * shade, 255), spec, vis_m, rng_m)
                poly = uv[[i + off for i in face]]
                _fill(img, mask, poly, col, rx0, ry0)
                if off and abs(nz) < 0.5:
                    _fill(img, None, _window(poly), wcol, rx0, ry0)
        hidden = _hide_by_waves(img, before, world, boat, pose, float(hull[:, 2].min()), rng_m, rx0, ry0, mask, k)
        drawn = int(np.count_nonzero(mask))
        total = drawn * max(full.area, 1e-9) / max(box.area, 1e-9)
        fraction = 0.0 if total <= 0 else max(0.0, (drawn - hidden) / total)
        return box, vis, min(1.0, fraction)


def _fixed(poly: np.ndarray) -> np.ndarray:
    """Continuous image coordinates (pixel i spans [i, i+1)) to OpenCV's 1/16-px fixed point,
    where integer coordinates are pixel centres."""
    return np.round((poly - 0.5) * 16.0).astype(np.int32)


def _fill(img: np.ndarray, mask: np.ndarray | None, poly: np.ndarray, col: np.ndarray, rx0: int, ry0: int) -> None:
    cv2.fillConvexPoly(img, _fixed(poly), tuple(float(v) for v in col), cv2.LINE_8, 4)
    if mask is not None:
        cv2.fillConvexPoly(mask, _fixed(poly - (rx0, ry0)), 255, cv2.LINE_8, 4)


def _window(poly: np.ndarray) -> np.ndarray:
    """A dark window band on a cabin side face ``(b0, b1, t1, t0)``."""
    b0, b1, t1, t0 = poly
    lo0, lo1 = b0 + 0.45 * (t0 - b0), b1 + 0.45 * (t1 - b1)
    hi0, hi1 = b0 + 0.8 * (t0 - b0), b1 + 0.8 * (t1 - b1)
    return np.array([lo0 + 0.12 * (lo1 - lo0), lo1 + 0.12 * (lo0 - lo1),
                     hi1 + 0.12 * (hi0 - hi1), hi0 + 0.12 * (hi1 - hi0)])


def _hide_by_waves(img: np.ndarray, before: np.ndarray, world: World, boat: Boat, pose: cam.CameraPose,
                   z_boat: float, rng_m: float, rx0: int, ry0: int, mask: np.ndarray, k: CameraIntrinsics) -> int:
    """Crests in front of a distant boat hide its lower part (the view grazes the sea at range).

    The crest line is the sea's elevation 1.5 m in front of the boat (toward the camera),
    amplified as seen from a low camera, weighted from 0 at 8 m to 1 at 33 m.
    """
    waves = world.waves
    weight = min(1.0, max(0.0, (rng_m - 8.0) / 25.0))
    if weight <= 0.0 or waves.amplitude_m <= 1e-4:
        return 0
    lx, ly = boat.x_m - float(pose.c_w[0]), boat.y_m - float(pose.c_w[1])
    norm = math.hypot(lx, ly) + 1e-12
    lx, ly = lx / norm, ly / norm
    half = 0.6 * max(boat.look.length_m, boat.look.beam_m)
    pts = []
    for f in np.linspace(-1.0, 1.0, 7):
        px, py = boat.x_m - ly * f * half, boat.y_m + lx * f * half
        eta = waves.elevation_slope(px - 1.5 * lx, py - 1.5 * ly, world.t_s)[0]
        crest = weight * max(0.0, 1.6 * (eta - z_boat) + 0.3 * waves.amplitude_m)
        pts.append((px, py, z_boat + crest))
    if max(p[2] - z_boat for p in pts) * k.fy_px / rng_m < 1.0:
        return 0  # crests under a pixel high: nothing hidden
    uv, depth = cam.project(np.array(pts), pose, k)
    if np.any(depth < cam.MIN_DEPTH_M):
        return 0
    h_roi, w_roi = before.shape[:2]
    local = uv - (rx0, ry0)
    poly = np.vstack([local, [[local[-1, 0], h_roi + 50], [local[0, 0], h_roi + 50]]])
    hide = np.zeros((h_roi, w_roi), np.uint8)
    cv2.fillPoly(hide, [_fixed(poly)], 255, cv2.LINE_8, 4)
    sel = hide > 0
    roi = img[ry0 : ry0 + h_roi, rx0 : rx0 + w_roi]
    roi[sel] = before[sel]
    return int(np.count_nonzero(sel & (mask > 0)))
