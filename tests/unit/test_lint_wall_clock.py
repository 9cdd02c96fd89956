"""The wall-clock rule of .ci/lint can fail: each kind of speed assertion is found, waits and stamps are not."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
from lint_wall_clock import findings  # noqa: E402  (tools/ is a folder of scripts, not a package)

CAUGHT = {
    "direct": "import time\ndef test_x():\n    assert time.monotonic() < 5\n",
    "elapsed": "import time\ndef test_x():\n    t0 = time.monotonic()\n    took_s = time.monotonic() - t0\n"
               "    assert took_s <= 0.5\n",
    "derived twice": "import time\ndef test_x():\n    t0 = time.perf_counter()\n    d = time.perf_counter() - t0\n"
                     "    ms = d * 1000\n    assert ms < 20\n",
    "tuple": "import time\ndef test_x(loop):\n    a, b = loop.t(), time.time()\n    assert time.time() - b > 1\n",
}
PASSED = {
    "a stamp carried along": "import time\ndef test_x():\n    r = (1, time.monotonic())\n    assert r == r\n",
    "the other of a tuple": "import time\ndef test_x(loop):\n    a, b = loop.t(), time.time()\n"
                            "    assert loop.t() - a > 0\n",
    "a message only": "import time\ndef test_x():\n    took = time.monotonic()\n    assert 1 < 2, f'{took}'\n",
}


@pytest.mark.parametrize("name", sorted(CAUGHT))
def test_a_speed_assertion_is_found(tmp_path: Path, name: str) -> None:
    path = tmp_path / "test_case.py"
    path.write_text(CAUGHT[name])
    assert len(list(findings(path))) == 1


@pytest.mark.parametrize("name", sorted(PASSED))
def test_what_is_not_a_speed_assertion_passes(tmp_path: Path, name: str) -> None:
    path = tmp_path / "test_case.py"
    path.write_text(PASSED[name])
    assert list(findings(path)) == []


def test_the_suite_itself_is_clean() -> None:
    tests = Path(__file__).resolve().parents[1]
    assert [f for p in sorted(tests.rglob("*.py")) for f in findings(p)] == []
