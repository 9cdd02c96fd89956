"""CPU camera renderer (NumPy + OpenCV): sky, sea, sun glint, boats, haze, lens effects, noise.

Speed comes from rendering sea and sky in a *level* camera (same position and heading, no roll
or pitch), where each pixel's ground point and range are fixed and tabled once, and warping
that image by the pure-rotation homography

    H = K C R_att^T C^T K^-1,   R_att = Ry(pitch) Rx(roll),   C = body-to-camera axes,

exact for a camera rotating about its centre, so the horizon tilts with the roll and moves with
the pitch. The sea is smooth, so it is shaded at half resolution and scaled up. Boats are drawn
afterwards in the tilted camera itself, so their pixels and ground-truth boxes come from one
projection. Haze ``I = J t + A (1 - t)``, ``t = exp(-beta d)`` per pixel and channel: the sea's
``J t + A (1 - t)`` and ``gain t`` are tabled per visibility, so a frame costs a texture lookup,
a multiply-add, one warp and the boats.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from usvdash.config import SimSettings
from usvdash.sim import camera as cam
from usvdash.sim.boats import BoatPainter
from usvdash.sim.lens import Lens
from usvdash.sim.seatexture import MipTexture
from usvdash.sim.visibility import VisibilitySpec, betas_bgr
from usvdash.types import Box, CameraFrame, CameraIntrinsics, Visibility

if TYPE_CHECKING:
    from usvdash.sim.world import World

SEA_NEAR_BGR = np.array([88.0, 66.0, 28.0], np.float32)  # looking down into the water
SEA_FAR_BGR = np.array([168.0, 148.0, 118.0], np.float32)  # grazing: reflects the sky
SKY_HORIZON_BGR = np.array([232.0, 214.0, 196.0], np.float32)
SKY_ZENITH_BGR = np.array([200.0, 140.0, 80.0], np.float32)
TEXTURE_MAX_RANGE_M = 1000.0  # beyond it the chop fades out (and coordinates stay small)
SEA_MAX_RANGE_M = 8000.0


class Renderer:
    """Renders ``World`` views; built once per world (tables depend on resolution and height)."""

    def __init__(self, settings: SimSettings, k: CameraIntrinsics, rng: np.random.Generator) -> None:
        self.s, self.k, self.rng = settings, k, rng
        w, h = k.width_px, k.height_px
        self.kmat = cam.intrinsic_matrix(k)
        self.kinv = np.linalg.inv(self.kmat)
        self.texture = MipTexture(rng, settings.sea.wave_direction_rad)
        self.lens = Lens(settings.camera, w, h, rng)
        self.painter = BoatPainter(k, self._sun_vector())
        self.last_visible_fraction = 1.0
        hc = settings.camera.mount_height_m
        # The level image is shaded at 1/scale resolution; sample (i, j) sits at full-res
        # coordinates ((j + 0.5) scale, (i + 0.5) scale). Rows below the principal point are sea.
        self.scale = 1 if w < 320 else 2 if w < 1000 else 3
        lh, lw = -(-h // self.scale), -(-w // self.scale)
        rows_v = (np.arange(lh) + 0.5) * self.scale
        self.v0 = int(np.count_nonzero(rows_v <= k.cy_px))  # first sea row (level-image index)
        self.level_shape = (lh, lw, 3)
        self.sea_u = (np.arange(lw) + 0.5) * self.scale
        self.sea_v = rows_v[self.v0 :]
        sh, sw = len(self.sea_v), lw
        tan_dep = (self.sea_v - k.cy_px) / k.fy_px
        fwd = hc / tan_dep
        ray_lat = -(self.sea_u - k.cx_px) / k.fx_px  # lateral over forward (+ = left)
        self.range_m = np.minimum(np.sqrt((fwd[:, None] ** 2) * (1 + ray_lat[None, :] ** 2) + hc * hc),
                                  SEA_MAX_RANGE_M).astype(np.float32)
        texel = self.texture.texel_m
        fwd_c = np.minimum(fwd, TEXTURE_MAX_RANGE_M)
        self.fwd_tx = np.ascontiguousarray(np.broadcast_to((fwd_c / texel)[:, None], (sh, sw)), np.float32)
        self.lat_tx = (ray_lat[None, :] * (fwd_c / texel)[:, None]).astype(np.float32)
        # Mip level per row from the ground footprint of a full-res pixel.
        gsd = (fwd / k.fx_px) ** 0.75 * (fwd * fwd / (hc * k.fy_px)) ** 0.25
        level = np.round(np.log2(np.maximum(gsd * self.scale / texel, 1e-6)))
        self.bands = _bands(np.clip(level, 0, self.texture.levels - 1).astype(int))
        fresnel = np.exp(-np.arctan(tan_dep) / 0.09)[:, None, None]
        base = SEA_NEAR_BGR * (1 - fresnel) + SEA_FAR_BGR * fresnel
        self.sea_base = np.ascontiguousarray(np.broadcast_to(base, (sh, sw, 3)), np.float32)
        far_fade = np.clip((TEXTURE_MAX_RANGE_M - fwd) / (0.7 * TEXTURE_MAX_RANGE_M), 0.0, 1.0)
        self.tex_gain = (34.0 * np.clip(np.arctan(tan_dep) / 0.12, 0.25, 1.0) * far_fade).astype(np.float32)
        # Fine ripples for the near rows (pixel footprint under two texels), 3.3x the chop's scale.
        self.detail_row0 = int(np.count_nonzero(gsd * self.scale / texel >= 2.0))
        dep = np.arctan(tan_dep)
        self.dep_rad = dep
        # Coarse grid for the swell shading (the PM waves themselves, in world coordinates).
        cw, ch = max(8, sw // 8), max(4, sh // 8)
        cu = np.linspace(self.sea_u[0], self.sea_u[-1], cw)
        cfwd = hc / ((np.linspace(self.sea_v[0], self.sea_v[-1], ch) - k.cy_px) / k.fy_px)
        self.c_fwd = np.repeat(cfwd[:, None], cw, axis=1)
        self.c_lat = -((cu - k.cx_px) / k.fx_px)[None, :] * cfwd[:, None]
        self.c_fade = np.exp(-self.c_fwd / 120.0)
        self.sky_elev = np.arctan(-((rows_v[: self.v0] - k.cy_px) / k.fy_px))

    # ------------------------------------------------------------------ visibility tables
    def set_visibility(self, spec: VisibilitySpec, visibility_m: float) -> None:
        """Re-table haze for a new visibility: ``C0 = J t + A (1 - t)``, ``G = gain t``."""
        # Everything is computed before anything is assigned: a failure leaves the old tables whole.
        air = np.asarray(spec.airlight_bgr, np.float32)
        t = np.exp(-self.range_m[..., None] * betas_bgr(spec, visibility_m)[None, None, :]).astype(np.float32)
        c0 = (self.sea_base * t + air * (1.0 - t)).astype(np.float32)
        g = (self.tex_gain[:, None, None] * t).astype(np.float32)
        f = math.exp(-visibility_m / 3000.0)  # how far the sky itself turns to airlight
        e = np.clip(self.sky_elev / 0.6, 0.0, 1.0) ** 0.6
        sky = (SKY_HORIZON_BGR * (1 - e[:, None]) + SKY_ZENITH_BGR * e[:, None]) * (1 - f) + air * f
        sky_rows = np.broadcast_to(sky[:, None, :], (self.v0, self.level_shape[1], 3))
        self.vis_spec, self.vis_m = spec, visibility_m
        self.t_sea, self.c0, self.g = t, c0, g
        self.sky = np.ascontiguousarray(sky_rows).astype(np.uint8)
        self.glow = self._make_glow()

    # ------------------------------------------------------------------ one frame
    def render(self, world: World, include_boats: bool = True) -> CameraFrame:
        """One frame; ``include_boats=False`` gives the empty sea (tests measure boats against it)."""
        k = self.k
        x, y, psi = world._state[:3]
        t = world.t_s
        level = np.empty(self.level_shape, np.uint8)
        level[: self.v0] = self.sky
        self._sun_glow(level, psi)
        level[self.v0 :] = self._sea(world, x, y, psi, t)
        roll, pitch = world.motion.roll_rad, world.motion.pitch_rad
        small = cv2.warpAffine(level, self.affine_small(roll, pitch), (level.shape[1], level.shape[0]),
                               flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        img = cv2.resize(small, (k.width_px, k.height_px), interpolation=cv2.INTER_LINEAR)
        box: Box | None
        vis: Visibility
        box, vis = None, "out_of_view"
        self.last_visible_fraction = 0.0
        if include_boats:
            pose = world.camera_pose()
            boats = sorted([world.target_boat, *world.distractors, *world.vessels, *world.still_boats],
                           key=lambda b: -math.hypot(b.x_m - pose.c_w[0], b.y_m - pose.c_w[1]))
            for boat in boats:
                drawn = self.painter.draw(img, world, boat, pose, self.vis_spec, self.vis_m)
                if boat is world.target_boat:
                    box, vis, self.last_visible_fraction = drawn
        else:
            box, vis = world.ground_truth_box()
        img = self.lens.apply(img, t)
        return CameraFrame(img, t, k, box, vis, roll, pitch)

    def affine(self, roll: float, pitch: float) -> np.ndarray:
        """Level-to-camera homography, linearised at the principal point (2 x 3).

        Lines map to lines under both maps and they agree to first order at the principal
        point, so the horizon (a line through it) lands exactly where H puts it; elsewhere the
        error is second order in the angles. An affine warp is the cheaper of the two.
        """
        hom = self.kmat @ cam.BODY_TO_CAM @ cam.rot_zyx(0.0, pitch, roll).T @ cam.BODY_TO_CAM.T @ self.kinv
        p0 = np.array([self.k.cx_px, self.k.cy_px, 1.0])
        q = hom @ p0
        jac = (hom[:2, :2] * q[2] - np.outer(q[:2], hom[2, :2])) / (q[2] * q[2])
        return np.hstack([jac, (q[:2] / q[2] - jac @ p0[:2])[:, None]])

    def affine_small(self, roll: float, pitch: float) -> np.ndarray:
        """``affine`` in level-image sample indices: ``q' = A q + (A 1 / 2 + b / s - 1 / 2)``."""
        a = self.affine(roll, pitch)
        jac, b = a[:, :2], a[:, 2]
        return np.hstack([jac, (0.5 * jac.sum(axis=1) + b / self.scale - 0.5)[:, None]])

    def _sea(self, world: World, x: float, y: float, psi: float, t: float) -> np.ndarray:
        c, sn = math.cos(psi), math.sin(psi)
        tx = self.texture
        drift = 0.35 * t  # chop drifting with the waves (m)
        ox = ((x + drift * math.cos(tx.direction_rad)) / tx.texel_m) % tx.size
        oy = ((y + drift * math.sin(tx.direction_rad)) / tx.texel_m) % tx.size
        # Texture coordinates: the level camera's ground grid rotated by the heading and shifted
        # by the position; texture rows are world y, columns world x.
        mx = cv2.addWeighted(self.fwd_tx, c, self.lat_tx, -sn, ox)
        my = cv2.addWeighted(self.fwd_tx, sn, self.lat_tx, c, oy)
        tex: np.ndarray = np.empty(mx.shape, np.float32)
        for lvl, r0, r1 in self.bands:
            tex[r0:r1] = cv2.remap(tx.levels_data[lvl], mx[r0:r1], my[r0:r1], cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_WRAP)
        d = self.detail_row0
        if d < tex.shape[0]:
            tex[d:] += 0.45 * cv2.remap(tx.levels_data[0], mx[d:] * 3.3, my[d:] * 3.3, cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_WRAP)
        # Swell: slope of the PM field on a coarse grid, scaled up.
        wx = x + c * self.c_fwd - sn * self.c_lat
        wy = y + sn * self.c_fwd + c * self.c_lat
        shade = np.zeros_like(wx)
        for amp, kx, ky, w, ph, kk in world.waves.components:
            shade += amp * kk * np.sin(kx * wx + ky * wy - w * t + ph) * (kx / kk * 0.6 + 0.4)
        shade = (shade * self.c_fade * 40.0).astype(np.float32)
        tex += cv2.resize(shade, (tex.shape[1], tex.shape[0]), interpolation=cv2.INTER_LINEAR)
        out = cv2.add(self.c0, cv2.multiply(cv2.merge((tex, tex, tex)), self.g))
        self._glint(out, tex, psi)
        return cv2.convertScaleAbs(cv2.max(out, 0.0))  # clamp, then saturate to 0..255

    def _sun_rel(self, psi: float) -> tuple[float, float] | None:
        """Image column of the sun's azimuth and its elevation (rad), or None when far off-axis."""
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
        j0 = int(np.searchsorted(self.sea_u, us - 3 * sigma_u))
        j1 = int(np.searchsorted(self.sea_u, us + 3 * sigma_u))
        rows = np.exp(-0.5 * (self.dep_rad / (elev * 0.9 + 0.02)) ** 2).astype(np.float32)
        r1 = int(np.count_nonzero(rows > 0.02))  # rows fall off with depression
        if j1 <= j0 or r1 <= 0:
            return
        cols = np.exp(-0.5 * ((self.sea_u[j0:j1] - us) / sigma_u) ** 2).astype(np.float32)
        sparkle = cv2.max(tex[:r1, j0:j1] - 1.0, 0.0)
        glint = rows[:r1, None] * cols[None, :] * ((gain * 9.0) * sparkle * sparkle
                                                  + gain * (70.0 if elev < 0.25 else 28.0))
        roi = out[:r1, j0:j1]
        cv2.add(roi, cv2.multiply(cv2.merge((glint, glint, glint)), self.t_sea[:r1, j0:j1]), dst=roi)

    def _sun_glow(self, level: np.ndarray, psi: float) -> None:
        sun = self._sun_rel(psi)
        if sun is None:
            return
        us, elev = sun
        r = self.glow.shape[0] // 2
        u0 = int(us / self.scale) - r
        v0 = int((self.k.cy_px - self.k.fy_px * math.tan(elev)) / self.scale) - r
        a0, b0 = max(0, u0), max(0, v0)
        a1, b1 = min(level.shape[1], u0 + 2 * r), min(self.v0, v0 + 2 * r)
        if a1 <= a0 or b1 <= b0:
            return
        roi = level[b0:b1, a0:a1]
        cv2.add(roi, self.glow[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0], dst=roi)

    def _make_glow(self) -> np.ndarray:
        """Sun disc and halo sprite (level-image samples); dimmer in fog and dust."""
        f = self.k.fx_px / self.scale
        r = int(f * 0.35)
        uu, vv = np.meshgrid(np.arange(-r, r) + 0.5, np.arange(-r, r) + 0.5)
        d2 = (uu * uu + vv * vv) / (f * 0.012) ** 2
        strength = 0.5 + 0.5 * (1.0 - math.exp(-self.vis_m / 600.0))
        glow = (np.exp(-d2 / 60.0) * 80.0 + np.clip(1.2 - d2, 0, 1) * 120.0) * strength
        return np.clip(glow[..., None] * np.array([0.85, 0.97, 1.0]), 0, 255).astype(np.uint8)

    def _sun_vector(self) -> np.ndarray:
        v = self.s.visibility
        el, az = math.radians(v.sun_elevation_deg), v.sun_azimuth_rad
        return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _bands(row_level: np.ndarray) -> list[tuple[int, int, int]]:
    """Runs of equal mip level: ``(level, first_row, end_row)``."""
    bands, start = [], 0
    for i in range(1, len(row_level) + 1):
        if i == len(row_level) or row_level[i] != row_level[start]:
            bands.append((int(row_level[start]), start, i))
            start = i
    return bands
