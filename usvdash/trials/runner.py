"""The closed-loop runner: the live loop core (``usvdash.live.LiveLoop``) on the simulator's clock.

A trial runs exactly what ``usvdash serve`` runs: perception (tracker, loss verdict, guidance),
the controller, the mixer and the supervisor, with a scripted operator who holds the lease, keeps
the link alive and arms once the tracker is initialised on the first frame's ground-truth box.
Only the clock differs: the loop is stepped (control at ``control.rate_hz``, the camera at
``sim.camera.fps``) as fast as the machine allows. With the ``oracle`` tracker nothing is rendered
(truth boxes on blank frames); any other tracker gets rendered frames. Errors are measured on the
truth; the controller sees only the navigation source.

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
from usvdash.errors import ConfigError
from usvdash.trials.scenarios import TrialSpec, sim_settings_for
from usvdash.types import GATE_MODES, VERDICTS, wrap_angle

MODES = ("track", "coast", "search", "hold", "range")
"""Guidance modes, stored by index in ``cam_mode``."""

# Perception verdicts are stored by index (usvdash.types.VERDICTS) in ``cam_verdict``, the
# supervisor's gate modes (usvdash.types.GATE_MODES) in ``ctl_gate``.

VIS_CODES = {"visible": 0, "partly_out_of_view": 1, "too_small": 2, "out_of_view": 3}

OPERATOR = "trial-operator"

RULES = ("head-on", "crossing-give-way", "crossing-stand-on", "overtaking", "overtaken")
"""The avoidance layer's COLREG rules, stored by index in ``ctl_rule`` (-1: none)."""

DEFAULT_CLEARANCE_M = 2.0
"""The clearance rule checks use when the settings have no ``pipeline.avoidance.clearance_m``."""


def run_one(spec: TrialSpec, settings: Settings, record_dir: Path | None = None, *,
            make_backend: Callable[[Settings, int, bool], Any] | None = None) -> dict[str, np.ndarray]:
    """One closed-loop run; returns its time series (control rate ``ctl_*``, camera rate ``cam_*``).

    With ``record_dir`` the run is also recorded there as MCAP (``usvdash-trial-<key>-*.mcap``),
    every frame and period (the loop waits for the recorder rather than drop). ``make_backend``
    ``(settings, seed, render)`` gives another world with the simulator's scene (``usvdash.sitl``).
    """
    from usvdash.live import LiveLoop, build_backend
    from usvdash.pipeline.trackers.switching import SwitchableTracker

    s = sim_settings_for(settings, spec)
    oracle = spec.tracker == "oracle"
    backend: Any = (make_backend(s, spec.seed, not oracle) if make_backend is not None
                    else build_backend(s, seed=spec.seed, render=not oracle))
    if oracle:
        tracker = SwitchableTracker("oracle", ground_truth=backend.truth_box)
    else:
        params = s.pipeline.tracker_params if spec.tracker == s.pipeline.tracker else {}
        tracker = SwitchableTracker(spec.tracker, **params)
    s = s.model_copy(update={"control": s.control.model_copy(update={"controller": spec.controller})})
    loop = LiveLoop(s, backend=backend, clock=backend.now_s, tracker=tracker, publish=False)
    if record_dir is not None:
        loop.start_recording(f"trial-{spec.key}", folder=record_dir, blocking=True)
    first_box = backend.truth_box()
    if first_box is None:
        raise ConfigError(f"trial {spec.key}: the target is not in view at t = 0")
    loop.acquire_lease(OPERATOR)
    loop.control_link_opened(OPERATOR)
    loop.select_target(OPERATOR, first_box)

    dt_c = 1.0 / s.control.rate_hz
    n_ctl = int(round(spec.duration_s / dt_c))
    ctl = {k: np.empty(n_ctl) for k in (
        "t", "x", "y", "psi", "u", "tx", "ty", "psi_d", "u_d", "left", "right", "sat", "fault", "gate",
        "avoid", "blocked", "rule", "nearest")}
    cam: dict[str, list[float]] = {
        k: [] for k in ("t", "px", "vis", "mode", "verdict", "range", "bearing", "iou")}
    k_cam = backend.world.intrinsics.cx_px
    truth = _TruthLog(backend.world, n_ctl)
    armed_once = False
    for k in range(n_ctl):
        t = backend.now_s()
        perceived = loop.perceive_once()
        if perceived is not None:
            if not armed_once:
                loop.arm(OPERATOR)  # refused (SupervisorError) if the first frame is not tracking
                armed_once = True
            box, visibility = perceived.truth_box, perceived.truth_visibility
            poses = backend.poses()
            usv, tgt = poses["usv"], poses["target"]
            cam["t"].append(t)
            cam["px"].append(box.center[0] - k_cam if box is not None else math.nan)
            cam["vis"].append(VIS_CODES[visibility or "out_of_view"])
            cam["mode"].append(MODES.index(perceived.guidance.mode))
            cam["verdict"].append(VERDICTS.index(perceived.verdict))
            track = perceived.track  # the tracker's box against the truth: was the verdict right?
            cam["iou"].append(track.box.iou(box) if track is not None and track.box is not None and box else 0.0)
            cam["range"].append(math.hypot(tgt["x_m"] - usv["x_m"], tgt["y_m"] - usv["y_m"]))
            cam["bearing"].append(wrap_angle(
                math.atan2(tgt["y_m"] - usv["y_m"], tgt["x_m"] - usv["x_m"]) - usv["psi_rad"]))
        loop.heartbeat(OPERATOR)
        poses = backend.poses()
        usv, tgt = poses["usv"], poses["target"]
        truth.record(k)
        setpoint = loop.setpoint
        out = loop.control_once(dt_c)
        row = (t, usv["x_m"], usv["y_m"], usv["psi_rad"], usv["u_m_s"], tgt["x_m"], tgt["y_m"],
               setpoint.psi_rad if setpoint else math.nan, setpoint.u_m_s if setpoint else math.nan,
               out.thrust.left_n, out.thrust.right_n, float(out.saturated), float(bool(out.faults)),
               float(GATE_MODES.index(out.decision.mode)), *_avoidance_row(loop.avoidance_decision))
        for key, value in zip(ctl, row, strict=True):
            ctl[key][k] = value
    loop.backend.close()
    if loop.recorder is not None:
        loop.recorder.close()
    series = {f"ctl_{k}": v for k, v in ctl.items()}
    series.update({f"cam_{k}": np.asarray(v, dtype=float) for k, v in cam.items()})
    series["meta_standoff_m"] = np.asarray(s.pipeline.guidance.standoff_m)
    series["meta_cam_dt_s"] = np.asarray(1.0 / s.sim.camera.fps)
    series["meta_ctl_dt_s"] = np.asarray(dt_c)
    series["meta_max_n"] = np.asarray(s.vehicle.thrusters.max_n)
    series["meta_holds"] = np.asarray(loop.supervisor.holds)
    series["meta_losses"] = np.asarray(loop.supervisor.losses)
    series.update(truth.series())
    avoidance = getattr(s.pipeline, "avoidance", None)
    series["meta_clearance_m"] = np.asarray(float(getattr(avoidance, "clearance_m", DEFAULT_CLEARANCE_M)))
    return series


def _avoidance_row(decision: Any) -> tuple[float, float, float, float]:
    """``ctl_avoid``, ``ctl_blocked`` (0/1), ``ctl_rule`` (index in ``RULES``, -1: none) and
    ``ctl_nearest`` (m, NaN: no scan) of the newest avoidance decision."""
    if decision is None:
        return 0.0, 0.0, -1.0, math.nan
    rule = float(RULES.index(decision.rule)) if decision.rule is not None else -1.0
    nearest = decision.nearest_m if decision.nearest_m is not None else math.nan
    return float(decision.active), float(decision.blocked), rule, nearest


class _TruthLog:
    """True hull-to-hull clearances and the other vessels' poses, per control step.

    ``ctl_clear_target`` (n,), ``ctl_clear_obstacles`` (n, obstacles), ``ctl_clear_vessels`` and
    ``ctl_vessel_x/_y/_psi`` (n, vessels); ``meta_vessel_rules`` the USV's COLREG role per vessel
    ("" for none). Reads the simulator world the backend exposes (no import of the simulator).
    """

    def __init__(self, world: Any, n: int) -> None:
        self.world = world
        no, nv = len(world.obstacles), len(world.vessels)
        self.target = np.empty(n)
        self.obstacles = np.empty((n, no))
        self.vessels = np.empty((n, nv))
        self.pose = np.empty((3, n, nv))

    def record(self, k: int) -> None:
        c = self.world.clearances()
        self.target[k] = c["target_m"]
        self.obstacles[k] = c["obstacles_m"]
        self.vessels[k] = c["vessels_m"]
        for i, v in enumerate(self.world.vessels):
            self.pose[:, k, i] = (v.x_m, v.y_m, v.psi_rad)

    def series(self) -> dict[str, np.ndarray]:
        return {
            "ctl_clear_target": self.target, "ctl_clear_obstacles": self.obstacles,
            "ctl_clear_vessels": self.vessels, "ctl_vessel_x": self.pose[0], "ctl_vessel_y": self.pose[1],
            "ctl_vessel_psi": self.pose[2],
            "meta_vessel_rules": np.asarray([r or "" for r in self.world.vessel_rules], dtype=np.str_),
        }


def _run_to_file(spec: TrialSpec, settings: Settings, path: Path) -> str | None:
    """Worker: run and save; returns None, or the traceback text of a failed run."""
    try:
        record_dir = path.parent.parent / "recordings" if settings.recording.enabled else None
        series = run_one(spec, settings, record_dir)
        tmp = path.with_suffix(".tmp.npz")
        arrays: dict[str, Any] = dict(series)  # numpy's stub reads ** as its allow_pickle flag
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)
        return None
    except Exception:  # recorded, counted and reported; the other runs go on
        return traceback.format_exc()


def _run_remote(
    spec: TrialSpec, settings: Settings, record_dir: Path | None
) -> tuple[dict[str, np.ndarray] | None, str | None]:
    """Dask worker: the run's series (the client writes them: a remote worker shares no folder)."""
    try:
        return run_one(spec, settings, record_dir), None
    except Exception:  # recorded by the client like a local failure
        return None, traceback.format_exc()


def _save(series: dict[str, np.ndarray], path: Path) -> None:
    tmp = path.with_suffix(".tmp.npz")
    arrays: dict[str, Any] = dict(series)
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


def run_all(
    specs: Sequence[TrialSpec],
    settings: Settings,
    out_dir: Path,
    *,
    workers: int = 1,
    on_done: Callable[[TrialSpec, str | None], Any] | None = None,
    scheduler: str | None = None,
) -> dict[str, str]:
    """Run every spec not yet on disk under ``out_dir/runs``; returns ``{key: traceback}`` of failures.

    ``workers > 1`` uses a process pool (one run per process at a time); ``scheduler`` runs on Dask
    instead: ``tcp://HOST:PORT`` of an existing scheduler, or ``local`` for a LocalCluster of
    ``workers`` processes (a remote scheduler's workers share no folder: their runs are not
    recorded). Every run is seeded, so the files are the same whichever way they ran.
    Failures are written to ``runs/<key>.error.txt`` and do not stop the others.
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

    if scheduler and todo:
        from distributed import as_completed

        from usvdash.bench.runner import dask_client

        address = None if scheduler == "local" else scheduler
        record_dir = out_dir / "recordings" if settings.recording.enabled and address is None else None
        with dask_client(max(1, workers), address, True) as client:
            futures = {client.submit(_run_remote, sp, settings, record_dir, pure=False,
                                     key=f"trial-{sp.key}"): sp for sp in todo}
            for fut in as_completed(futures):
                sp = futures[fut]
                series, err = fut.result()
                if series is not None:
                    _save(series, runs / f"{sp.key}.npz")
                finish(sp, err)
        return failures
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
