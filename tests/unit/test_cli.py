"""The one entry point: help lists every command; bad input exits 2 with a message."""

from __future__ import annotations

import subprocess
import sys

import pytest

from usvdash.cli import COMMANDS, main


def test_help_lists_every_command() -> None:
    out = subprocess.run([sys.executable, "-m", "usvdash", "--help"], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    for name in ("serve", "sim", "dataset", "bench", "trial", "models"):
        assert name in COMMANDS and name in out


def test_every_command_builds_its_parser(capsys: pytest.CaptureFixture[str]) -> None:
    for name in COMMANDS:
        try:
            main([name, "--help"])
        except SystemExit as exc:
            assert exc.code == 0, name
        out = capsys.readouterr().out
        assert "usage: usvdash " + name in out, name


def test_bad_setting_exits_2_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["serve", "--controller", "mpc"]) == 2
    err = capsys.readouterr().err
    assert "controller 'mpc' unknown" in err and "lqr" in err
    assert main(["serve", "--port", "99999"]) == 2
    assert "api.port" in capsys.readouterr().err
