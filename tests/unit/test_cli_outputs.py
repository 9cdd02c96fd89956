"""What ``identify`` and ``export`` print (issue 26, item 10): every row explained, every file named,
progress while a recording is exported."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from usvdash.cli import main


def test_identify_explains_its_rows_and_names_fit_png(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ident"
    assert main(["identify", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "nan" not in text.lower()
    assert "95% interval" in text.splitlines()[0]
    for line in text.splitlines():
        if "error -100" in line:
            assert "interval includes 0" in line, line
    assert "fit.png" in text.splitlines()[-1] and (out / "fit.png").is_file()


def test_identify_rows_say_derived_and_unresolved() -> None:
    from usvdash.identify.cli import _line

    derived = _line("t_s", 1.3, math.nan, 1.38, -5.5)
    assert "nan" not in derived and "no interval" in derived
    assert "interval includes 0" in _line("g_1_s2", 2e-15, 0.01, 0.002, -100.0)
    assert "interval includes 0" not in _line("m_kg", 44.5, 0.2, 42.0, 5.9)
    assert "interval includes 0" not in _line("asymmetry", -2e-5, 7e-5, 0.0, None)  # the truth is 0


def test_export_shows_progress_and_lists_the_sequences(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.integration.test_recording_replay import record_sim_run

    recording = record_sim_run(tmp_path / "rec", "csrt", 2.0)
    assert main(["export", str(recording), "--out", str(tmp_path / "otb")]) == 0
    captured = capsys.readouterr()
    assert f"export: reading {recording}" in captured.err
    assert "export: " in captured.err and "frame" in captured.err  # the tqdm bar, on stderr
    listed = [line for line in captured.out.splitlines() if line.startswith("export: ")]
    assert len(listed) == 1 and "frames; labels: simulator truth" in listed[0]
    frames = int(listed[0].split("(")[1].split()[0])
    assert f"{frames}/{frames}" in captured.err  # the bar reached the end
