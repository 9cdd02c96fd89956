"""The import contracts (pyproject's ``[tool.importlinter]``) can fail: each one is broken on purpose.

A contract that names modules which no longer exist, or that the code routes around, keeps passing
whatever the code does. Here a copy of the package gets one forbidden import per contract and
``lint-imports`` must report exactly that contract broken; the checkout itself must keep all of them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")

# contract name (as in pyproject.toml) -> (module file that gets the import, the forbidden import)
BREAKS: dict[str, tuple[str, str]] = {
    "usvdash.sim is imported only by its backend and the composition root":
        ("usvdash/pipeline/guidance.py", "import usvdash.sim.world"),
    "usvdash.control never imports usvdash.pipeline or usvdash.api":
        ("usvdash/control/base.py", "import usvdash.pipeline.guidance"),
    "nothing imports usvdash.api but the command line that starts the server":
        ("usvdash/pipeline/perception.py", "import usvdash.api.routes"),
}


def _contract_names() -> list[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [c["name"] for c in config["tool"]["importlinter"]["contracts"]]


def _lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([str(LINT_IMPORTS), "--no-cache", "--config", str(root / "pyproject.toml")],
                          cwd=root, env=env, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def lint_imports_available() -> None:
    if not LINT_IMPORTS.exists():
        pytest.skip(f"lint-imports not found beside {sys.executable}: run `make install-dev`")


def test_every_contract_has_a_break_here() -> None:
    assert sorted(_contract_names()) == sorted(BREAKS), "add the new contract's break to BREAKS"


def test_the_checkout_keeps_every_contract(lint_imports_available: None) -> None:
    result = _lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    for name in BREAKS:
        assert f"{name} KEPT" in result.stdout


def test_each_contract_fails_on_its_forbidden_import(tmp_path: Path, lint_imports_available: None) -> None:
    shutil.copytree(ROOT / "usvdash", tmp_path / "usvdash",
                    ignore=shutil.ignore_patterns("__pycache__", "models", "*.onnx"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    for path, line in BREAKS.values():
        module = tmp_path / path
        module.write_text(module.read_text() + f"\n{line}  # broken on purpose\n")
    result = _lint_imports(tmp_path)
    assert result.returncode != 0
    for name in BREAKS:
        assert f"{name} BROKEN" in result.stdout, result.stdout
