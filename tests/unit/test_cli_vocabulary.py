"""The words the command line offers (issue 26, item 10): the same sea presets in every command, every
scenario named in ``--help``, and outputs that say what they are.

The names written out for ``--help`` (``usvdash.presets``, ``dataset_cli``) are checked against the
registries that own them, so a new scenario or condition cannot go missing from the help.
"""

from __future__ import annotations

import re
import typing
from pathlib import Path

import pytest

from usvdash.cli import build_parser, main
from usvdash.presets import PRESETS, VISIBILITY_NAMES, scenario_names


def _help(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *argv: str) -> str:
    monkeypatch.setenv("COLUMNS", "2000")  # one line per option: no name broken at a hyphen
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_the_written_out_names_match_their_registries() -> None:
    from usvdash.config import ScenarioName
    from usvdash.sim.dataset import CONDITIONS
    from usvdash.sim.dataset_cli import CONDITION_NAMES
    from usvdash.sim.target import SCENARIOS
    from usvdash.sim.visibility import VISIBILITIES
    from usvdash.trials.scenarios import SCENARIOS as TRIAL_SCENARIOS

    assert scenario_names() == list(typing.get_args(ScenarioName))
    assert sorted(scenario_names()) == sorted(SCENARIOS)
    assert sorted(scenario_names(without=("waypoints",))) == sorted(TRIAL_SCENARIOS)
    assert VISIBILITY_NAMES == tuple(VISIBILITIES)
    assert CONDITION_NAMES == tuple(CONDITIONS)


@pytest.mark.parametrize("command", ["serve", "sim", "trial", "fake-autopilot"])
def test_help_names_every_scenario_and_every_sea_preset(
    command: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from usvdash.sim.target import SCENARIOS
    from usvdash.trials.scenarios import SCENARIOS as TRIAL_SCENARIOS

    text = _help(capsys, monkeypatch, command)
    scenario_line = next(line for line in text.splitlines() if line.strip().startswith("--scenario"))
    named = set(re.findall(r"[a-z]+(?:-[a-z]+)*", scenario_line.split(None, 2)[-1]))
    assert set(TRIAL_SCENARIOS if command == "trial" else SCENARIOS) <= named
    sea_line = next(line for line in text.splitlines() if line.strip().startswith("--sea"))
    assert all(name in sea_line for name in PRESETS), sea_line


def test_dataset_synth_takes_every_sea_preset_and_applies_it(tmp_path: Path) -> None:
    small = ["dataset", "synth", "--sequences", "1", "--frames", "2", "--width", "96", "--height", "64"]
    first = {}
    for sea in ("calm", "storm"):
        assert main([*small, "--sea", sea, "--out", str(tmp_path / sea)]) == 0
        first[sea] = sorted((tmp_path / sea).rglob("00000001.jpg"))[0].read_bytes()
    assert first["calm"] != first["storm"]  # the preset reached the renderer (dust, waves, lens)
    for word in PRESETS:
        assert build_parser(["dataset"]).parse_args(["dataset", "synth", "--out", "o", "--sea", word]).sea == word


def test_fake_autopilot_takes_every_sea_preset() -> None:
    for word in PRESETS:
        args = build_parser(["fake-autopilot"]).parse_args(["fake-autopilot", "--sea", word])
        assert args.sea == word
    with pytest.raises(SystemExit) as exc:
        build_parser(["fake-autopilot"]).parse_args(["fake-autopilot", "--sea", "choppy"])
    assert exc.value.code == 2


def test_a_one_seed_trial_reports_no_spread(tmp_path: Path) -> None:
    out = tmp_path / "t"
    assert main(["trial", "--scenario", "line", "--sea", "calm", "--controller", "pid", "--seeds", "1",
                 "--duration-s", "2", "--workers", "1", "--no-record", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    row = next(line for line in report.splitlines() if line.startswith("| pid | 1 |"))
    assert "±" not in row and "n/a" not in row.split("|")[3]


def test_a_two_seed_summary_keeps_its_spread() -> None:
    from usvdash.trials.report import _pm

    assert _pm({"n": 2, "mean": {"k": 1.5}, "std": {"k": 0.25}}, "k") == "1.5 ± 0.25"
    assert _pm({"n": 1, "mean": {"k": 1.5}, "std": {"k": 0.0}}, "k") == "1.5"


def test_sheet_writes_outside_the_tracked_docs_by_default() -> None:
    out = Path(build_parser(["sheet"]).parse_args(["sheet"]).out)
    assert "docs" not in out.parts and out.suffix == ".png"
