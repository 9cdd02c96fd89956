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


def test_serve_takes_the_sea_presets_of_sim_and_trial() -> None:
    import argparse

    from usvdash.api import cli as serve_cli
    from usvdash.config import load_settings
    from usvdash.presets import PRESETS

    parser = argparse.ArgumentParser()
    serve_cli.add_arguments(parser)
    for name in PRESETS:
        settings = serve_cli._apply_cli(load_settings(None), parser.parse_args(["--sea", name]))
        assert settings.sim.sea.state == PRESETS[name]["sea"]["state"]
    storm = serve_cli._apply_cli(load_settings(None), parser.parse_args(["--sea", "storm"]))
    assert storm.sim.visibility.kind == "dust" and storm.sim.sea.gain == 0.5


def test_serve_refuses_a_taken_port_before_printing_tokens(capsys: pytest.CaptureFixture[str]) -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        assert main(["serve", "--port", str(port), "--no-viser", "--tracker", "csrt"]) == 2
    out, err = capsys.readouterr()
    assert f"api.port: cannot listen on 127.0.0.1:{port}" in err and "--port" in err
    assert "token" not in out and "dashboard at" not in out
