"""``usvdash --help``, every command's ``--help`` and argument errors load none of the heavy code.

Behaviour, not timing: a subprocess builds the parser and reports which modules it imported.
(bench/bench_cli_startup.py times the same commands.)
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from usvdash.cli import COMMANDS

HEAVY = ("fastapi", "uvicorn", "cv2", "onnxruntime", "torch", "scipy", "matplotlib", "dask", "pydantic",
         "mcap", "usvdash.live", "usvdash.api.app", "usvdash.sim.world", "usvdash.recording.recorder",
         "usvdash.pipeline.trackers.calibration", "usvdash.trials.runner", "usvdash.config")
"""pydantic (the settings) alone takes about a second to import: no --help or argument error needs it."""
PROBE = """
import contextlib, io, json, sys
from usvdash.cli import main
err = io.StringIO()
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
    try:
        code = main(sys.argv[1:])
    except SystemExit as exc:
        code = exc.code
print(json.dumps({"code": code, "err": err.getvalue(), "modules": sorted(sys.modules)}))
"""


def _probe(*argv: str, cwd: Path | None = None) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True,
                         timeout=120, check=True, cwd=cwd).stdout
    result: dict = json.loads(out.strip().splitlines()[-1])
    return result


def _heavy(modules: list[str]) -> list[str]:
    return [m for m in modules if any(m == h or m.startswith(h + ".") for h in HEAVY)]


HELP = [["--help"], *([c, "--help"] for c in COMMANDS), ["dataset", "synth", "--help"],
        *(["models", a, "--help"] for a in ("list", "fetch", "verify"))]
"""Every command's --help (and the sub-commands')."""

ARGUMENT_ERRORS = [
    ["nope"], ["serve", "--sea", "choppy"], ["serve", "--tracker", "nope"], ["serve", "--controller", "nope"],
    ["sim", "--sea", "choppy", "--out", "o"], ["sim", "--scenario", "zigzag", "--out", "o"],
    ["sim", "--fps", "500", "--out", "o"], ["dataset", "synth", "--sea", "choppy", "--out", "o"],
    ["dataset", "synth", "--frames", "0", "--out", "o"], ["sheet", "--out", "x.jpg"],
    ["trial", "--sea", "hurricane"], ["trial", "--scenario", "zigzag"], ["trial", "--controller", "mpc"],
    ["trial", "--tracker", "sift"], ["trial", "--seeds", "0"], ["identify", "--log-step", "a.csv"],
    ["fake-autopilot", "--loss", "2"], ["fake-autopilot", "--sea", "choppy"],
    ["export", "missing.mcap", "--out", "o"], ["export-ros2", "missing.mcap", "o"],
    ["replay", "missing.mcap"], ["replay", "x.mcap", "--tracker", "nope"],
    ["train", "nope", "--out", "o"], ["models", "list", "nope"], ["bench", "run"],
]
"""Bad options, names and files: refused (exit 2) before anything heavy loads."""


@pytest.mark.parametrize("argv", HELP, ids=lambda a: " ".join(a))
def test_every_help_imports_nothing_heavy(argv: list[str]) -> None:
    result = _probe(*argv)
    assert result["code"] == 0
    assert _heavy(result["modules"]) == []


@pytest.mark.parametrize("argv", ARGUMENT_ERRORS, ids=lambda a: " ".join(a))
def test_argument_errors_exit_2_importing_nothing_heavy(argv: list[str], tmp_path: Path) -> None:
    result = _probe(*argv, cwd=tmp_path)
    assert result["code"] == 2, result["err"]
    assert result["err"].strip(), "an argument error says what is wrong"
    assert _heavy(result["modules"]) == []


def test_top_level_help_imports_no_command_module() -> None:
    modules = _probe("--help")["modules"]
    assert [m for m in {m for _, (m, _h) in COMMANDS.items()} if m in modules] == []
