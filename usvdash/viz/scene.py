"""The 3D view: USV, target, their trails, the camera frustum, the LiDAR returns and the obstacle
tracks with the heading avoidance chose, in a viser scene.

viser serves it on 127.0.0.1 only (it has no authentication); the API proxies it under /viz/.
A daemon thread samples the telemetry bus at ``rate_hz``, so the scene never slows the loop.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
from collections import deque

import numpy as np
import viser

from usvdash.pipeline.telemetry import TelemetryBus

TRAIL_POINTS = 600
TRAIL_JUMP_M = 5.0


def _yaw_wxyz(psi_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``psi_rad`` about +z."""
    return (math.cos(psi_rad / 2), 0.0, 0.0, math.sin(psi_rad / 2))


class Scene3D:
    """A viser server mirroring the world from the telemetry bus."""

    def __init__(self, bus: TelemetryBus, *, port: int = 0, hfov_deg: float = 60.0,
                 aspect: float = 4 / 3, rate_hz: float = 10.0) -> None:
        self._bus = bus
        with contextlib.redirect_stdout(io.StringIO()):  # its banner would point users past our auth
            self._server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        self._hide_own_panel()
        scene = self._server.scene
        scene.set_up_direction("+z")
        # Start from high behind the USV's start, looking at where the target begins.
        self._server.initial_camera.position = (-12.0, -18.0, 16.0)
        self._server.initial_camera.look_at = (10.0, 0.0, 0.0)
        scene.add_grid("/sea", width=200.0, height=200.0, cell_size=5.0, section_size=25.0,
                       cell_color=(40, 90, 140), section_color=(30, 60, 110))
        self._usv = scene.add_box("/usv", color=(240, 160, 20), dimensions=(1.5, 0.8, 0.4))
        self._target = scene.add_box("/target", color=(230, 230, 230), dimensions=(2.0, 0.9, 0.6))
        self._frustum = scene.add_camera_frustum(
            "/usv/camera", fov=math.radians(hfov_deg), aspect=aspect, scale=0.8, thickness=0.03,
            color=(255, 200, 0),
            # camera looks along +x of the boat: rotate the frustum's +z onto +x
            wxyz=(0.5, -0.5, 0.5, -0.5), position=(0.4, 0.0, 0.6),
        )
        self._trails: dict[str, deque[tuple[float, float, float]]] = {
            "usv": deque(maxlen=TRAIL_POINTS), "target": deque(maxlen=TRAIL_POINTS)}
        self._shown_tracks = 0
        self._shown_detour = False
        self._period_s = 1.0 / rate_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="usvdash-viz", daemon=True)
        self._thread.start()

    def _hide_own_panel(self) -> None:
        """viser's control panel would cover the scene inside the dashboard: no logo, no share
        button, and the panel minimized to its bar (where this viser version can)."""
        gui = self._server.gui
        gui.configure_theme(dark_mode=True, show_logo=False, show_share_button=False)
        panel = getattr(gui, "main_panel", None)
        if panel is not None and hasattr(panel, "minimize"):
            panel.minimize()

    @property
    def port(self) -> int:
        return self._server.get_port()

    def _run(self) -> None:
        last_version = -1
        while not self._stop.wait(self._period_s):
            version = self._bus.version("telemetry")
            sample = self._bus.latest("telemetry")
            if sample is None or version == last_version:
                continue
            last_version = version
            self._update(sample)

    def _update(self, sample: dict) -> None:
        self._update_avoidance(sample)
        for key, handle, colour in (("usv", self._usv, (240, 160, 20)),
                                    ("target", self._target, (230, 230, 230))):
            pose = sample[key]
            handle.position = (pose["x_m"], pose["y_m"], 0.2)
            handle.wxyz = _yaw_wxyz(pose["psi_rad"])
            trail = self._trails[key]
            if trail and math.dist(trail[-1][:2], (pose["x_m"], pose["y_m"])) > TRAIL_JUMP_M:
                trail.clear()  # the world was reset: do not draw a line across the jump
            trail.append((pose["x_m"], pose["y_m"], 0.05))
            if len(trail) >= 2:
                pts = np.asarray(trail, dtype=np.float32)
                segments = np.stack([pts[:-1], pts[1:]], axis=1)
                self._server.scene.add_line_segments(
                    f"/trail_{key}", segments, colors=colour, thickness=0.08
                )

    def _update_avoidance(self, sample: dict) -> None:
        """Returns, tracks and the chosen heading, placed in the world from the USV's pose."""
        view, usv = sample.get("avoidance"), sample.get("usv")
        if not view or not usv:
            return
        scene = self._server.scene
        c, s = math.cos(usv["psi_rad"]), math.sin(usv["psi_rad"])

        def world(x_fwd: np.ndarray, y_left: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return usv["x_m"] + c * x_fwd - s * y_left, usv["y_m"] + s * x_fwd + c * y_left

        scan = view.get("scan")
        if scan and scan.get("ranges_cm"):
            r = np.asarray(scan["ranges_cm"], dtype=np.float64) / 100.0
            a = scan["angle_min_rad"] + scan["angle_step_rad"] * np.arange(r.size)
            hit = r > 0
            wx, wy = world(r[hit] * np.cos(a[hit]), r[hit] * np.sin(a[hit]))
            pts = np.column_stack((wx, wy, np.full(wx.shape, 0.3))).astype(np.float32)
            if len(pts):
                scene.add_point_cloud("/scan", pts, colors=(95, 211, 243), point_size=0.15)
        tracks = view.get("tracks") or []
        for i in range(len(tracks), self._shown_tracks):
            scene.remove_by_name(f"/tracks/{i}")
        for i, t in enumerate(tracks):
            wx, wy = world(np.asarray([t["x_m"]]), np.asarray([t["y_m"]]))
            colour = (62, 207, 91) if t["is_target"] else (255, 159, 67) if t["moving"] else (138, 143, 152)
            scene.add_icosphere(f"/tracks/{i}", radius=max(0.3, float(t["radius_m"])), color=colour,
                                opacity=0.35, position=(float(wx[0]), float(wy[0]), 0.3))
        self._shown_tracks = len(tracks)
        way = view.get("detour_m") or []
        if len(way) > 1:
            wx, wy = world(np.asarray([p[0] for p in way]), np.asarray([p[1] for p in way]))
            path = np.column_stack((wx, wy, np.full(wx.shape, 0.5)))
            scene.add_line_segments("/detour", np.stack((path[:-1], path[1:]), axis=1).astype(np.float32),
                                    colors=(242, 194, 48), thickness=0.08)
        elif self._shown_detour:
            scene.remove_by_name("/detour")
        self._shown_detour = len(way) > 1
        chosen = view.get("chosen_rel_rad")
        if chosen is not None:
            ex, ey = world(np.asarray([6.0 * math.cos(chosen)]), np.asarray([6.0 * math.sin(chosen)]))
            seg = np.asarray([[[usv["x_m"], usv["y_m"], 0.5], [ex[0], ey[0], 0.5]]], dtype=np.float32)
            scene.add_line_segments("/chosen_heading", seg, colors=(242, 194, 48), thickness=0.15)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._server.stop()
