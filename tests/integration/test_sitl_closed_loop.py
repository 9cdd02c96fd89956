"""The closed loop through ArduPilot Rover SITL: ``usvdash trial --world sitl`` as a user runs it.

A real ``usvdash`` subprocess starts SITL with ``rover.sh`` (``--sitl-dir``), waits for it to arm
in GUIDED, and follows the simulator's triangle target for ``DURATION_S`` of SITL time (from 15 m
out to the stand-off, then along the first leg) while ArduPilot's own speed and steering loops
and its motorboat physics move the boat; the camera is rendered from the pose SITL reports and
the truth comes from the same scene. At speedup 0.5: the shared CI machine cannot render, track
and talk MAVLink in real time (docs/hardware.md).
Checks: the target stayed in view, the range converged to the standoff, no collision, the boat
was moved by SITL (it drove), and the run says how well the loop kept SITL's pace.

The evasive target on the one-rudder hull (``--sitl-model motorboat``): at about 25 s it turns
back at the boat, which must back off with its bow on the target, on Rover's own reversed
steering (docs/hardware.md, "Two hulls").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from .sitl import sitl_dir

pytestmark = pytest.mark.sitl

DURATION_S = 30.0  # the approach and the first leg: the corners are the 120 s runs' (docs)
SPEEDUP = 0.5
RUN_TIMEOUT_S = 420.0  # 60 s of wall at speedup 0.5, SITL's EKF (up to ~45 s) and a loaded machine


EVASIVE_S = 45.0  # the target turns back at the boat at about 25 s


def _trial(out: Path, scenario: str, duration_s: float, *extra: str) -> dict[str, float]:
    """One ``usvdash trial --world sitl`` subprocess; its metrics."""
    cmd = [sys.executable, "-m", "usvdash", "trial", "--world", "sitl", "--sitl-dir", str(sitl_dir()),
           "--sitl-speedup", str(SPEEDUP), "--scenario", scenario, "--sea", "calm",
           "--tracker", "nanotrack", "--controller", "pid", "--seeds", "1",
           "--duration-s", str(duration_s), "--lock-s", "15", "--no-record", "--out", str(out), *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=False,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})
    print(done.stdout[-2000:])
    assert done.returncode == 0, done.stderr[-3000:]
    metrics: dict[str, float] = json.loads((out / "metrics.json").read_text())["runs"][0]["metrics"]
    print({k: metrics[k] for k in ("in_view_pct", "range_rms_m", "min_distance_m", "track_losses")})
    return metrics


@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_triangle_target_followed_through_sitl(tmp_path: Path) -> None:
    out = tmp_path / "trial"
    metrics = _trial(out, "triangle", DURATION_S, "--sitl-model", "motorboat-skid")  # the twin-thruster hull
    assert metrics["in_view_pct"] >= 90.0
    assert metrics["min_distance_m"] >= 3.0  # followed, did not run into it
    run = np.load(next((out / "runs").glob("*.npz")))
    standoff = float(run["meta_standoff_m"])
    t, rng = run["cam_t"], run["cam_range"]
    start_err = abs(float(rng[0]) - standoff)
    end_err = float(np.nanmean(np.abs(rng[t >= t[-1] - 10.0] - standoff)))
    print(f"range error: {start_err:.1f} m at the start, {end_err:.2f} m over the last 10 s")
    assert start_err > 4.0  # the scene starts the target well beyond the standoff
    assert end_err < 2.0  # SITL's boat closed in and held the standoff
    path_m = float(np.sum(np.hypot(np.diff(run["ctl_x"]), np.diff(run["ctl_y"]))))
    assert path_m > 10.0  # it drove: the pose the camera saw came from SITL moving
    assert float(run["ctl_t"][-1]) >= DURATION_S - 0.1  # SITL's clock: at least the asked time
    timing = json.loads((out / "sitl.json").read_text())
    (entry,) = timing.values()
    print("loop against SITL:", entry)
    assert entry["periods"] > 0 and entry["stalls"] == 0


@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_a_target_coming_back_is_kept_in_view_backing_off_on_the_rudder_hull(tmp_path: Path) -> None:
    out = tmp_path / "trial"
    metrics = _trial(out, "evasive", EVASIVE_S)  # the default hull: one rudder
    assert metrics["in_view_pct"] >= 90.0
    assert metrics["min_distance_m"] >= 3.0  # it backed off instead of closing in
    run = np.load(next((out / "runs").glob("*.npz")))
    astern_s = float(np.sum(run["ctl_u"] < -0.2) * float(run["meta_ctl_dt_s"]))
    print(f"astern for {astern_s:.1f} s, fastest {float(run['ctl_u'].min()):.2f} m/s")
    assert astern_s > 5.0  # the target came back at it: SITL's boat backed
    t, psi = run["ctl_t"], np.unwrap(run["ctl_psi"])
    k = max(1, int(round(0.5 / float(run["meta_ctl_dt_s"]))))  # the turn rate over 0.5 s
    rate = (psi[k:] - psi[:-k]) / (t[k:] - t[:-k])
    astern = run["ctl_u"][k:] < -0.2
    print(f"turn rate astern: max {float(np.max(np.abs(rate[astern]))):.2f} rad/s")
    assert float(np.max(np.abs(rate[astern]))) < 0.6  # no spin astern (the skid hull's: 1.4-2.2 rad/s)
