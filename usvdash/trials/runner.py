"""The closed-loop runner: simulator -> perception -> guidance -> controller -> mixer -> simulator.

Perception and guidance run at the camera rate (``sim.camera.fps``), the controller at
``control.rate_hz``; the world integrates in between (RK4 at ``sim.dt_s``). The controller sees
the IMU and DVL, never the truth. With the ``oracle`` tracker nothing is rendered (truth boxes
by projection); any other tracker gets rendered frames and is initialised on the first frame's
ground-truth box.

Each run writes one ``runs/<key>.npz`` (the raw time series); existing files are skipped, so an
interrupted trial resumes. Metrics, plots and the report read only those files.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usvdash.config import Settings
from usvdash.errors import ConfigError, TrackerFault
from usvdash.trials.scenarios import TrialSpec, sim_settings_for
from usvdash.types import Box, Setpoint, Thrust, TrackResult, VehicleState, Wrench, wrap_angle

MODES = ("track", "coast", "search", "hold")
"""Guidance modes, stored by index in ``cam_mode``."""

VIS_CODES = {"visible": 0, "partly_out_of_view": 1, "too_small": 2, "out_of_view": 3}


def run_one(spec: TrialSpec, settings: Settings) -> dict[str, np.ndarray]:
    """One closed-loop run; returns its time series (control rate ``ctl_*``, camera rate ``cam_*``)."""
    from usvdash.control import Mixer, make_controller
    from usvdash.pipeline.guidance import Guidance
    from usvdash.pipeline.trackers import make_tracker
    from usvdash.sim.world import World

    s = sim_settings_for(settings, spec)
    world = World(s.sim, seed=spec.seed)
    gains = s.control.gains.get(spec.controller, {})
    ctrl = make_controller(spec.controller, vehicle=s.sim.vehicle, thrusters=s.sim.thrusters, **gains)
    mixer = Mixer.from_settings(s.sim.thrusters)
    guidance = Guidance(s.pipeline.guidance, world.intrinsics)
    oracle = spec.tracker == "oracle"
    gt: list[Box | None] = [None]
    if oracle:
        tracker = make_tracker("oracle", ground_truth=lambda: gt[0])
        blank = np.zeros((world.intrinsics.height_px, world.intrinsics.width_px, 3), np.uint8)
    else:
        params = s.pipeline.tracker_params if spec.tracker == s.pipeline.tracker else {}
        tracker = make_tracker(spec.tracker, **params)

    def perceive(first: bool) -> tuple[TrackResult, Box | None, str]:
        if oracle:
            box, vis = world.ground_truth_box()
            gt[0] = box
            image = blank
        else:
            frame = world.render()
            box, vis, image = frame.gt_box, frame.visibility or "out_of_view", frame.image
        if first:
            if box is None:
                raise ConfigError(f"trial {spec.key}: the target is not in view at t = 0")
            tracker.init(image, box)
            return TrackResult(box, 1.0, True), box, vis
        try:
            return tracker.update(image), box, vis
        except TrackerFault:
            return TrackResult(None, 0.0, False), box, vis

    dt_c = 1.0 / s.control.rate_hz
    cam_dt = 1.0 / s.sim.camera.fps
    n_ctl = int(round(spec.duration_s / dt_c))
    ctl = {k: np.empty(n_ctl) for k in (
        "t", "x", "y", "psi", "u", "tx", "ty", "psi_d", "u_d", "left", "right", "sat", "fault")}
    cam: dict[str, list[float]] = {k: [] for k in ("t", "px", "vis", "mode", "range", "bearing")}
    setpoint: Setpoint | None = None
    next_cam_t = 0.0
    for k in range(n_ctl):
        t = world.t_s
        if t + 1e-9 >= next_cam_t:
            track, box, vis = perceive(first=(k == 0))
            out = guidance.update(track, world.imu(), world.lidar(), world.dvl(), t)
            setpoint = out.setpoint
            usv, tgt = world.usv, world.target
            cam["t"].append(t)
            cam["px"].append(box.center[0] - world.intrinsics.cx_px if box is not None else math.nan)
            cam["vis"].append(VIS_CODES[vis])
            cam["mode"].append(MODES.index(out.mode))
            cam["range"].append(math.hypot(tgt.x_m - usv.x_m, tgt.y_m - usv.y_m))
            cam["bearing"].append(
                wrap_angle(math.atan2(tgt.y_m - usv.y_m, tgt.x_m - usv.x_m) - usv.psi_rad))
            next_cam_t += cam_dt
        imu, dvl = world.imu(), world.dvl()
        state = VehicleState(psi_rad=imu.yaw_rad, u_m_s=dvl.u_m_s, r_rad_s=imu.yaw_rate_rad_s,
                             roll_rad=imu.roll_rad, pitch_rad=imu.pitch_rad, t_s=t)
        if setpoint is None:
            ctrl.reset()
            thrust, saturated, fault = Thrust.zero(), False, False
        else:
            wrench: Wrench = ctrl.step(state, setpoint, dt_c)
            mixed = mixer.mix_info(wrench)
            thrust, saturated, fault = mixed.thrust, mixed.saturated, ctrl.fault is not None
        usv, tgt = world.usv, world.target
        row = (t, usv.x_m, usv.y_m, usv.psi_rad, usv.u_m_s, tgt.x_m, tgt.y_m,
               setpoint.psi_rad if setpoint else math.nan, setpoint.u_m_s if setpoint else math.nan,
               thrust.left_n, thrust.right_n, float(saturated), float(fault))
        for key, value in zip(ctl, row, strict=True):
            ctl[key][k] = value
        world.step(thrust, dt_c)
    series = {f"ctl_{k}": v for k, v in ctl.items()}
    series.update({f"cam_{k}": np.asarray(v, dtype=float) for k, v in cam.items()})
    series["meta_standoff_m"] = np.asarray(s.pipeline.guidance.standoff_m)
    series["meta_cam_dt_s"] = np.asarray(cam_dt)
    series["meta_ctl_dt_s"] = np.asarray(dt_c)
    series["meta_max_n"] = np.asarray(s.sim.thrusters.max_n)
    return series


def _run_to_file(spec: TrialSpec, settings: Settings, path: Path) -> str | None:
    """Worker: run and save; returns None, or the traceback text of a failed run."""
    try:
        series = run_one(spec, settings)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **series)
        tmp.replace(path)
        return None
    except Exception:  # recorded, counted and reported; the other runs go on
        return traceback.format_exc()


def run_all(
    specs: Sequence[TrialSpec],
    settings: Settings,
    out_dir: Path,
    *,
    workers: int = 1,
    on_done: Callable[[TrialSpec, str | None], Any] | None = None,
) -> dict[str, str]:
    """Run every spec not yet on disk under ``out_dir/runs``; returns ``{key: traceback}`` of failures.

    ``workers > 1`` uses a process pool (one run per process at a time); failures are written to
    ``runs/<key>.error.txt`` and do not stop the others.
    """
    runs = out_dir / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    todo = [sp for sp in specs if not (runs / f"{sp.key}.npz").is_file()]
    for sp in specs:
        if sp not in todo and on_done:
            on_done(sp, None)
    failures: dict[str, str] = {}

    def finish(sp: TrialSpec, err: str | None) -> None:
        if err is not None:
            failures[sp.key] = err
            (runs / f"{sp.key}.error.txt").write_text(err)
        if on_done:
            on_done(sp, err)

    if workers <= 1 or len(todo) <= 1:
        for sp in todo:
            finish(sp, _run_to_file(sp, settings, runs / f"{sp.key}.npz"))
        return failures
    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_run_to_file, sp, settings, runs / f"{sp.key}.npz"): sp for sp in todo}
        for fut in cf.as_completed(futures):
            finish(futures[fut], fut.result())
    return failures


def load_run(out_dir: Path, spec: TrialSpec) -> dict[str, np.ndarray]:
    with np.load(out_dir / "runs" / f"{spec.key}.npz") as data:
        return {k: data[k] for k in data.files}
