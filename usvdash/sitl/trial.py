"""``usvdash trial --world sitl``: the trial scenarios with ArduPilot SITL moving the own ship.

Every run is the embedded trial's run (``usvdash.trials.runner.run_one``: the same loop, scripted
operator, truth and series) on a ``SitlBackend``, one after the other on one autopilot, at SITL's
pace (its clock is the run's). The report is the trial's (``metrics.json``, ``report.md``), plus
``sitl.json``: per run, how well the loop kept up with SITL (late periods, stalls).
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from usvdash.config import Settings
from usvdash.trials.scenarios import TrialSpec

AUTOPILOT_PID_GAINS: dict[str, float] = {
    "kp_u_n_s_m": 0.0, "ki_u_n_m": 0.0,  # surge: feed-forward only, the target speed is u_d
    "kp_psi_n_rad": 60.0, "ki_psi_n_rad_s": 0.0, "kd_psi_n_s_rad": 0.0,  # turn rate ~ heading error
}
"""``pid`` as an outer loop over ArduPilot's own speed and turn-rate loops: the thrust it asks
becomes GUIDED targets through the vehicle model (``MavlinkActuator.targets_for``), so its model-
based integrators and gains (designed for thrust into a hull) would wind up against the autopilot's
and oscillate (seen: speed -0.8..2.0 m/s for setpoints of -0.2..0.5 m/s). Used unless the settings give
``control.gains.pid``."""


def autopilot_gains(settings: Settings) -> tuple[Settings, bool]:
    """``settings`` with ``AUTOPILOT_PID_GAINS`` for ``pid`` unless it has its own; and whether."""
    if "pid" in settings.control.gains:
        return settings, False
    gains = {**settings.control.gains, "pid": dict(AUTOPILOT_PID_GAINS)}
    return settings.model_copy(update={"control": settings.control.model_copy(update={"gains": gains})}), True


def run_sitl_trials(specs: Sequence[TrialSpec], settings: Settings, out_dir: Path, *,
                    connection: str, speedup: float = 1.0, astern_turns: bool = False,
                    record_dir: Path | None = None) -> tuple[dict[str, str], dict[str, Any]]:
    """Run every spec not yet on disk; returns ``({key: traceback}, {key: timing})``.

    ``timing`` is ``SitlBackend.timing()`` with the run's wall seconds; it is also written to
    ``out_dir/sitl.json`` (merged with earlier runs).
    """
    from usvdash.sitl.backend import SitlBackend
    from usvdash.trials.runner import _save, run_one

    runs = out_dir / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    timing_path = out_dir / "sitl.json"
    timings: dict[str, Any] = json.loads(timing_path.read_text()) if timing_path.is_file() else {}
    failures: dict[str, str] = {}
    for spec in specs:
        path = runs / f"{spec.key}.npz"
        if path.is_file():
            continue
        made: list[SitlBackend] = []

        def make(s: Settings, seed: int, render: bool, made: list[SitlBackend] = made) -> SitlBackend:
            made.append(SitlBackend(s, seed=seed, render=render, connection=connection, speedup=speedup,
                                    astern_turns=astern_turns))
            return made[-1]

        t0 = time.perf_counter()
        try:
            _save(run_one(spec, settings, record_dir, make_backend=make), path)
        except Exception:  # recorded and reported like the embedded trial's failures
            failures[spec.key] = traceback.format_exc()
            (runs / f"{spec.key}.error.txt").write_text(failures[spec.key])
        finally:
            for backend in made:  # run_one closes it; after a failure it may not have
                backend.close()
        if made:
            timings[spec.key] = {**made[-1].timing(), "wall_s": round(time.perf_counter() - t0, 2),
                                 "speedup": speedup}
    timing_path.write_text(json.dumps(timings, indent=2) + "\n")
    return failures, timings


__all__ = ["run_sitl_trials"]
