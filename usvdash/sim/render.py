"""CPU camera renderer (NumPy + OpenCV): sky, sea, sun glint, boats, haze, lens effects, noise.

Speed comes from rendering the sea and sky once per frame in a *level* camera (same position
and heading, no roll or pitch), where each pixel's ground point and range are fixed and
precomputed, and then warping that image with the pure-rotation homography

    H = K C R_att^T C^T K^-1,   R_att = Ry(pitch) Rx(roll),   C = body-to-camera axes

which is exact for a camera rotating about its centre (so the horizon tilts by the roll and
moves with the pitch). Boats are then drawn directly in the tilted camera, so their pixels and
ground-truth boxes come from the same projection. Haze: ``I = J t + A (1 - t)`` per pixel and
channel with ``t = exp(-beta d)``; the sea's ``J t`` and ``A (1 - t)`` terms are tabled per
visibility, so a frame costs a texture lookup, a multiply-add, one warp and the boats.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from usvdash.config import SimSettings
from usvdash.sim import camera as cam
from usvdash.sim.lens import Lens
from usvdash.sim.seatexture import MipTexture
from usvdash.sim.visibility import VisibilitySpec, attenuate_colour, betas_bgr
from usvdash.types import CameraFrame, CameraIntrinsics

if TYPE_CHECKING:
    from usvdash.sim.target import Boat
    from usvdash.sim.world import World

SEA_NEAR_BGR = np.array([88.0, 66.0, 28.0], np.float32)  # looking down into the water
SEA_FAR_BGR = np.array([168.0, 148.0, 118.0], np.float32)  # grazing: reflects the sky
SKY_HORIZON_BGR = np.array([232.0, 214.0, 196.0], np.float32)
SKY_ZENITH_BGR = np.array([200.0, 140.0, 80.0], np.float32)
TEXTURE_MAX_RANGE_M = 400.0
SEA_MAX_RANGE_M = 8000.0
WINDOW_BGR = np.array([45.0, 40.0, 35.0], np.float32)


class Renderer:
    """Renders ``World`` views; built once per world (tables depend on resolution and height)."""

    def __init__(self, settings: SimSettings, k: CameraIntrinsics, rng: np.random.Generator) -> None:
        self.s, self.k, self.rng = settings, k, rng
        w, h = k.width_px, k.height_px
        self.kmat = cam.intrinsic_matrix(k)
        self.kinv = np.linalg.inv(self.kmat)
        self.texture = MipTexture(rng, settings.sea.wave_direction_rad)
        self.lens = Lens(settings.camera, w, h, rng)
        self.last_visible_fraction = 1.0
        hc = settings.camera.mount_height_m
        # Level camera: rows below the principal point see the sea.
        self.v0 = int(math.floor(k.cy_px)) + 1
        vs = np.arange(self.v0, h, dtype=np.float64) + 0.5
        us = np.arange(w, dtype=np.float64) + 0.5
        tan_dep = (vs - k.cy_px) / k.fy_px  # tangent of the depression angle
        fwd = hc / tan_dep  # forward ground distance per row
        lat = -((us - k.cx_px) / k.fx_px)[None, :] * fwd[:, None]  # + = left
        self.range_m = np.minimum(np.sqrt(fwd[:, None] ** 2 + lat**2 + hc**2), SEA_MAX_RANGE_M).astype(np.float32)
        fwd_c = np.minimum(fwd, TEXTURE_MAX_RANGE_M)
        lat_c = -((us - k.cx_px) / k.fx_px)[None, :] * fwd_c[:, None]
        texel = self.texture.texel_m
        self.fwd_tx = np.ascontiguousarray(np.broadcast_to(fwd_c[:, None] / texel, lat_c.shape), np.float32)
        self.lat_tx = (lat_c / texel).astype(np.float32)
        # Mip level per row from the ground footprint of a pixel (geometric mean of both axes).
        gsd = (fwd / k.fx_px) ** 0.75 * (fwd * fwd / (hc * k.fy_px)) ** 0.25
        self.row_level = np.clip(np.round(np.log2(np.maximum(gsd / texel, 1e-6))), 0, self.texture.levels - 1).astype(int)
        fresnel = np.exp(-np.arctan(tan_dep) / 0.09)[:, None, None]
        self.sea_base = (SEA_NEAR_BGR * (1 - fresnel) + SEA_FAR_BGR * fresnel).astype(np.float32)
        self.sea_base = np.ascontiguousarray(np.broadcast_to(self.sea_base, (len(vs), w, 3)))
        # Texture contrast: strong near, fading where the ground is seen at grazing angles.
        self.tex_gain = (34.0 * np.clip(np.arctan(tan_dep) / 0.12, 0.25, 1.0)).astype(np.float32)
        # Coarse grid for the swell shading (PM waves, exact in world coordinates).
        self.cgrid = (max(8, w // 16), max(4, (h - self.v0) // 16))
        cu = np.linspace(0.5, w - 0.5, self.cgrid[0])
        cv_ = np.linspace(self.v0 + 0.5, h - 0.5, self.cgrid[1])
        cfwd = hc / ((cv_ - k.cy_px) / k.fy_px)
        self.c_fwd = np.broadcast_to(cfwd[:, None], (len(cv_), len(cu))).copy()
        self.c_lat = -((cu - k.cx_px) / k.fx_px)[None, :] * cfwd[:, None]
        self.c_fade = np.exp(-self.c_fwd / 120.0)
        vv = (np.arange(self.v0) + 0.5 - k.cy_px) / k.fy_px
        self.sky_elev = np.arctan(-vv)  # elevation of each sky row (rad)

    # ------------------------------------------------------------------ visibility tables
    def set_visibility(self, spec: VisibilitySpec, visibility_m: float) -> None:
        """Re-table haze for a new visibility: ``C0 = J t + A (1 - t)``, ``G = gain t``."""
        self.vis_spec, self.vis_m = spec, visibility_m
        self.airlight = np.asarray(spec.airlight_bgr, np.float32)
        t = np.exp(-self.range_m[..., None] * betas_bgr(spec, visibility_m)[None, None, :])
        self.t_sea = t.astype(np.float32)
        self.c0 = (self.sea_base * t + self.airlight * (1.0 - t)).astype(np.float32)
        self.g = (self.tex_gain[:, None, None] * t).astype(np.float32)
        f = math.exp(-visibility_m / 3000.0)  # how much the sky itself turns to airlight
        e = np.clip(self.sky_elev / 0.6, 0.0, 1.0) ** 0.6
        sky = SKY_HORIZON_BGR * (1 - e[:, None]) + SKY_ZENITH_BGR * e[:, None]
        sky = sky * (1 - f) + self.airlight * f
        self.sky = np.ascontiguousarray(np.broadcast_to(sky[:, None, :], (self.v0, self.k.width_px, 3))).astype(np.uint8)
        self.glow = self._make_glow()

    # ------------------------------------------------------------------ one frame
    def render(self, world: World, include_boats: bool = True) -> CameraFrame:
        k, s = self.k, self.s
        x, y, psi = world._state[:3]
        t = world.t_s
        level = np.empty((k.height_px, k.width_px, 3), np.uint8)
        level[: self.v0] = self.sky
        self._sun_glow(level, psi)
        level[self.v0 :] = self._sea(world, x, y, psi, t)
        roll, pitch = world.motion.roll_rad, world.motion.pitch_rad
        img = cv2.warpAffine(level, self._affine(roll, pitch), (k.width_px, k.height_px),
                             flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT)
        pose = world.camera_pose()
        box, vis = None, "out_of_view"
        self.last_visible_fraction = 0.0
        if include_boats:
            boats = sorted([world.target_boat, *world.distractors],
                           key=lambda b: -math.hypot(b.x_m - pose.c_w[0], b.y_m - pose.c_w[1]))
            for boat in boats:
                drawn = self._draw_boat(img, world, boat, pose)
                if boat is world.target_boat:
                    box, vis, self.last_visible_fraction = drawn
            if box is None:
                box, vis = world.ground_truth_box()
        else:
            box, vis = world.ground_truth_box()
        img = self.lens.apply(img, t)
        return CameraFrame(img, t, k, box, vis, roll, pitch)  # type: ignore[arg-type]

    def _affine(self, roll: float, pitch: float) -> np.ndarray:
        """Level-to-camera homography, linearised at the principal point (2 x 3).

        Lines map to lines under both, and they agree to first order at the principal point,
        so the horizon (a line through it in the level image) is placed exactly; elsewhere the
        error is second order in the angles. Nearest-neighbour warping keeps it ~1.5 ms.
        """
        hom = self.kmat @ cam.BODY_TO_CAM @ cam.rot_zyx(0.0, pitch, roll).T @ cam.BODY_TO_CAM.T @ self.kinv
        p0 = np.array([self.k.cx_px, self.k.cy_px, 1.0])
        q = hom @ p0
        jac = (hom[:2, :2] * q[2] - np.outer(q[:2], hom[2, :2])) / (q[2] * q[2])
        return np.hstack([jac, (q[:2] / q[2] - jac @ p0[:2])[:, None]])

    def _sea(self, world: World, x: float, y: float, psi: float, t: float) -> np.ndarray:
        c, sn = math.cos(psi), math.sin(psi)
        tx = self.texture
        drift = 0.35 * t  # chop drifting with the waves (m)
        ox = ((x + drift * math.cos(tx.direction_rad)) / tx.texel_m) % tx.size
        oy = ((y + drift * math.sin(tx.direction_rad)) / tx.texel_m) % tx.size
        # Texture coordinates: rotate the level-camera ground grid by the heading, shift by position;
        # the texture is stored with rows = world y and columns = world x.
        mx = cv2.addWeighted(self.fwd_tx, c, self.lat_tx, -sn, ox)
        my = cv2.addWeighted(self.fwd_tx, sn, self.lat_tx, c, oy)
        tex = np.empty(mx.shape, np.float32)
        for lvl, r0, r1 in self._bands():
            tex[r0:r1] = cv2.remap(tx.levels_data[lvl], mx[r0:r1], my[r0:r1], cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_WRAP)
        # Swell: slope of the PM field along the sun direction, on a coarse grid, resized.
        wx = x + c * self.c_fwd - sn * self.c_lat
        wy = y + sn * self.c_fwd + c * self.c_lat
        shade = np.zeros_like(wx)
        for amp, kx, ky, w, ph, kk in world.waves.components:
            shade += amp * kk * np.sin(kx * wx + ky * wy - w * t + ph) * (kx / kk * 0.6 + 0.4)
        shade = (shade * self.c_fade * 40.0).astype(np.float32)
        tex += cv2.resize(shade, (tex.shape[1], tex.shape[0]), interpolation=cv2.INTER_LINEAR)
        out = cv2.add(self.c0, cv2.multiply(cv2.merge((tex, tex, tex)), self.g))
        self._glint(out, tex, psi)
        return cv2.convertScaleAbs(out)  # saturates to 0..255

    def _bands(self) -> list[tuple[int, int, int]]:
        if not hasattr(self, "_band_cache"):
            bands, start = [], 0
            rl = self.row_level
            for i in range(1, len(rl) + 1):
                if i == len(rl) or rl[i] != rl[start]:
                    bands.append((int(rl[start]), start, i))
                    start = i
            self._band_cache = bands
        return self._band_cache

    def _sun_rel(self, psi: float) -> tuple[float, float] | None:
        """Image column of the sun's azimuth and its elevation, or None when behind."""
        rel = math.remainder(self.s.visibility.sun_azimuth_rad - psi, 2 * math.pi)
        if abs(rel) > math.radians(80):
            return None
        return self.k.cx_px - self.k.fx_px * math.tan(rel), math.radians(self.s.visibility.sun_elevation_deg)

    def _glint(self, out: np.ndarray, tex: np.ndarray, psi: float) -> None:
        """Sun glitter: a column of light below the sun, sparkling on the crests of the chop."""
        gain = self.s.visibility.glint_gain
        sun = self._sun_rel(psi)
        if sun is None or gain <= 0:
            return
        us, elev = sun
        sigma_u = self.k.fx_px * (0.06 + 1.5 / (1 + 20 * elev))
        u0, u1 = max(0, int(us - 3 * sigma_u)), min(self.k.width_px, int(us + 3 * sigma_u) + 1)
        rows = self.glint_rows(elev)
        r1 = int(np.searchsorted(-rows, -0.02))  # rows fall off with depression
        if u1 <= u0 or r1 <= 0:
            return
        cols = np.exp(-0.5 * ((np.arange(u0, u1) + 0.5 - us) / sigma_u) ** 2).astype(np.float32)
        prof = rows[:r1, None] * cols[None, :]
        sparkle = cv2.max(tex[:r1, u0:u1] - 1.0, 0.0)
        glint = prof * ((gain * 9.0) * sparkle * sparkle + gain * (70.0 if elev < 0.25 else 28.0))
        roi = out[:r1, u0:u1]
        cv2.add(roi, cv2.multiply(cv2.merge((glint, glint, glint)), self.t_sea[:r1, u0:u1]), dst=roi)

    def glint_rows(self, elev: float) -> np.ndarray:
        """Row profile of the glitter: strongest near the horizon for a low sun (monotone)."""
        key = round(elev, 4)
        if getattr(self, "_glint_key", None) != key:
            dep = np.arctan((np.arange(self.v0, self.k.height_px) + 0.5 - self.k.cy_px) / self.k.fy_px)
            self._glint_rows = np.exp(-0.5 * (dep / (elev * 0.9 + 0.02)) ** 2).astype(np.float32)
            self._glint_key = key
        return self._glint_rows

    def _sun_glow(self, level: np.ndarray, psi: float) -> None:
        sun = self._sun_rel(psi)
        if sun is None:
            return
        us, elev = sun
        vs = self.k.cy_px - self.k.fy_px * math.tan(elev)
        r = self.glow.shape[0] // 2
        u0, v0 = int(us) - r, int(vs) - r
        a0, b0 = max(0, u0), max(0, v0)
        a1, b1 = min(self.k.width_px, u0 + 2 * r), min(self.v0, v0 + 2 * r)
        if a1 <= a0 or b1 <= b0:
            return
        roi = level[b0:b1, a0:a1]
        cv2.add(roi, self.glow[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0], dst=roi)

    def _make_glow(self) -> np.ndarray:
        r = int(self.k.fx_px * 0.35)
        uu, vv = np.meshgrid(np.arange(-r, r) + 0.5, np.arange(-r, r) + 0.5)
        d2 = (uu * uu + vv * vv) / (self.k.fx_px * 0.012) ** 2
        strength = math.exp(-self.vis_m / 600.0) * 0.5 + 0.5
        glow = (np.exp(-d2 / 60.0) * 80.0 + np.clip(1.2 - d2, 0, 1) * 120.0) * strength
        return np.clip(glow[..., None] * np.array([0.85, 0.97, 1.0]), 0, 255).astype(np.uint8)

    # ------------------------------------------------------------------ boats
    def _draw_boat(self, img: np.ndarray, world: World, boat: Boat, pose: cam.CameraPose):
        k = self.k
        mesh, hull, cabin = world.boat_points(boat)
        pts = np.vstack([hull, cabin])
        uv, depth = cam.project(pts, pose, k)
        box, vis, full = cam.box_and_visibility(uv, depth, k.width_px, k.height_px)
        if box is None or full is None:
            return box, vis, 0.0
        rng_m = float(np.linalg.norm(pts.mean(axis=0) - pose.c_w))
        # Region of interest (the full box, 2 px margin, clipped) for masks and wave hiding.
        rx0, ry0 = max(0, int(math.floor(full.x)) - 2), max(0, int(math.floor(full.y)) - 2)
        rx1 = min(k.width_px, int(math.ceil(full.x + full.w)) + 3)
        ry1 = min(k.height_px, int(math.ceil(full.y + full.h)) + 3)
        before = img[ry0:ry1, rx0:rx1].copy()
        mask = np.zeros((ry1 - ry0, rx1 - rx0), np.uint8)
        sun = self._sun_vector()
        for solid, faces, colour in ((hull, mesh.hull_faces, boat.look.hull_bgr),
                                     (cabin, mesh.cabin_faces, boat.look.cabin_bgr)):
            centre = solid.mean(axis=0)
            base = np.asarray(colour, np.float32)
            off = len(hull) if solid is cabin else 0
            for face in faces:
                p = solid[list(face)]
                n = np.cross(p[1] - p[0], p[2] - p[0])
                if np.dot(n, p.mean(axis=0) - centre) < 0:
                    n = -n
                if np.dot(n, pose.c_w - p[0]) <= 0:
                    continue  # back face
                n = n / (np.linalg.norm(n) + 1e-12)
                shade = 0.6 + 0.4 * max(0.0, float(np.dot(n, sun))) + (0.08 if n[2] > 0.9 else 0.0)
                col = attenuate_colour(np.minimum(base * shade, 255), self.vis_spec, self.vis_m, rng_m)
                poly = uv[[i + off for i in face]]
                self._fill(img, mask, poly, col, rx0, ry0)
                if solid is cabin and abs(n[2]) < 0.5:
                    win = self._window(poly)
                    wcol = attenuate_colour(WINDOW_BGR, self.vis_spec, self.vis_m, rng_m)
                    self._fill(img, None, win, wcol, rx0, ry0)
        hidden = self._hide_by_waves(img, before, world, boat, pose, hull, rng_m, rx0, ry0, mask)
        drawn = int(np.count_nonzero(mask))
        clipped_area, full_area = box.area, max(full.area, 1e-9)
        total = drawn * full_area / max(clipped_area, 1e-9)
        fraction = 0.0 if total <= 0 else max(0.0, (drawn - hidden) / total)
        return box, vis, min(1.0, fraction)

    @staticmethod
    def _fill(img: np.ndarray, mask: np.ndarray | None, poly: np.ndarray, col: np.ndarray, rx0: int, ry0: int) -> None:
        fixed = np.round(poly * 16.0).astype(np.int32)
        cv2.fillConvexPoly(img, fixed, tuple(float(c) for c in col), cv2.LINE_AA, 4)
        if mask is not None:
            local = np.round((poly - (rx0, ry0)) * 16.0).astype(np.int32)
            cv2.fillConvexPoly(mask, local, 255, cv2.LINE_8, 4)

    @staticmethod
    def _window(poly: np.ndarray) -> np.ndarray:
        """A dark window band on a cabin side face ``(b0, b1, t1, t0)``."""
        b0, b1, t1, t0 = poly
        lo0, lo1 = b0 + 0.45 * (t0 - b0), b1 + 0.45 * (t1 - b1)
        hi0, hi1 = b0 + 0.8 * (t0 - b0), b1 + 0.8 * (t1 - b1)
        shrink = lambda a, b: (a + 0.12 * (b - a), b + 0.12 * (a - b))  # noqa: E731
        lo0, lo1 = shrink(lo0, lo1)
        hi0, hi1 = shrink(hi0, hi1)
        return np.array([lo0, lo1, hi1, hi0])

    def _sun_vector(self) -> np.ndarray:
        v = self.s.visibility
        el, az = math.radians(v.sun_elevation_deg), v.sun_azimuth_rad
        return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])

    def _hide_by_waves(self, img, before, world, boat, pose, hull, rng_m, rx0, ry0, mask) -> int:
        """Crests between camera and boat hide its lower part at long range (grazing view)."""
        weight = min(1.0, max(0.0, (rng_m - 8.0) / 25.0))
        if weight <= 0.0 or world.waves.amplitude_m <= 1e-4:
            return 0
        los = np.array([boat.x_m - pose.c_w[0], boat.y_m - pose.c_w[1]])
        los /= np.linalg.norm(los) + 1e-12
        side = np.array([-los[1], los[0]])
        half = 0.6 * max(boat.look.length_m, boat.look.beam_m)
        z_boat = float(hull[:, 2].min())
        pts = []
        for f in np.linspace(-1.0, 1.0, 7):
            p = np.array([boat.x_m, boat.y_m]) + side * f * half - los * 1.5
            eta = world.waves.elevation_slope(float(p[0]), float(p[1]), world.t_s)[0]
            crest = weight * max(0.0, 1.6 * (eta - z_boat) + 0.3 * world.waves.amplitude_m)
            pts.append((p[0] + los[0] * 1.5, p[1] + los[1] * 1.5, z_boat + crest))
        uv, depth = cam.project(np.array(pts), pose, self.k)
        if np.any(depth < cam.MIN_DEPTH_M):
            return 0
        h_roi, w_roi = before.shape[:2]
        local = uv - (rx0, ry0)
        poly = np.vstack([local, [[local[-1, 0], h_roi + 50], [local[0, 0], h_roi + 50]]])
        hide = np.zeros((h_roi, w_roi), np.uint8)
        cv2.fillPoly(hide, [np.round(poly * 16).astype(np.int32)], 255, cv2.LINE_8, 4)
        sel = hide > 0
        roi = img[ry0 : ry0 + h_roi, rx0 : rx0 + w_roi]
        roi[sel] = before[sel]
        return int(np.count_nonzero(sel & (mask > 0)))
