"""``usvdash trial`` end to end: files written, resume, and bad input listing the choices."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from usvdash.cli import main


def test_trial_writes_metrics_figures_report_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "t"
    argv = ["trial", "--scenario", "line", "--sea", "calm", "--controller", "pid,lqr", "--seeds", "2",
            "--duration-s", "6", "--workers", "2", "--out", str(out)]
    assert main(argv) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert len(doc["runs"]) == 4 and len(doc["summary"]) == 2 and doc["failed"] == {}
    assert {r["controller"] for r in doc["runs"]} == {"pid", "lqr"}
    for g in doc["summary"]:
        assert g["n"] == 2 and g["mean"]["in_view_pct"] == 100.0
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["kind"] for r in rows].count("run") == 4 and [r["kind"] for r in rows].count("std") == 2
    for stem in ("traj", "errors", "thrust"):
        png = out / f"{stem}_line_calm_oracle.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    report = (out / "report.md").read_text()
    assert "## line, calm sea, tracker oracle" in report and "traj_line_calm_oracle.png" in report
    # Resume: the run files are reused, not recomputed.
    runs = sorted((out / "runs").glob("*.npz"))
    assert len(runs) == 4
    stamps = [p.stat().st_mtime_ns for p in runs]
    assert main(argv[:-1] + [str(out)]) == 0
    assert [p.stat().st_mtime_ns for p in runs] == stamps


@pytest.mark.parametrize(("flag", "value", "message"), [
    ("--controller", "pid,mpc", "controller 'mpc' unknown; choose one of: lqr, pid, smc"),
    ("--sea", "hurricane", "sea 'hurricane' unknown; choose one of: calm, "),
    ("--scenario", "zigzag", "scenario 'zigzag' unknown; choose one of: circle, crossing-port, "
     "crossing-starboard, evasive, gap, head-on, keep-in, line, overtaken, overtaking, pier, slalom, triangle"),
    ("--tracker", "sift", "tracker 'sift' unknown; choose one of: "),
    ("--seeds", "0", "--seeds must be >= 1, got 0"),
])
def test_bad_input_exits_2_with_the_choices(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str, value: str, message: str
) -> None:
    assert main(["trial", flag, value, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "metrics.json").exists()


def test_unknown_gain_in_settings_is_refused_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("control:\n  gains:\n    pid: {kp: 3.0}\n")
    out = tmp_path / "o"
    rc = main(["--config", str(cfg), "trial", "--scenario", "line", "--sea", "calm", "--controller", "pid",
               "--seeds", "1", "--duration-s", "1", "--workers", "1", "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "control.gains.pid: controller 'pid' has no parameter 'kp'; choose from: kp_psi_n_rad" in err
    assert not out.exists()


def test_a_failing_run_is_recorded_and_the_others_go_on(tmp_path: Path) -> None:
    """A run that raises is written to runs/<key>.error.txt, counted, and the trial returns 1."""
    from usvdash.config import load_settings
    from usvdash.trials import TrialSpec, run_all

    settings = load_settings()
    good = TrialSpec("line", "calm", "pid", "oracle", 0, 1.0)
    bad = TrialSpec("line", "calm", "pid", "oracle", 1, 1.0)
    bad_settings = settings.model_copy(deep=True)
    bad_settings.control.gains = {"pid": {"kp": 1.0}}
    failures = run_all([bad], bad_settings, tmp_path) | run_all([good], settings, tmp_path)
    assert list(failures) == [bad.key]
    error_text = (tmp_path / "runs" / f"{bad.key}.error.txt").read_text()
    assert "has no parameter 'kp'; choose from: kp_psi_n_rad" in error_text
    assert (tmp_path / "runs" / f"{good.key}.npz").is_file()
