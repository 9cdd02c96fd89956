"""Lint: no test asserts on the machine's speed.

A test that compares a wall-clock reading (``time.monotonic()``, ``time.perf_counter()``,
``time.time()``, their ``_ns`` forms) or a value computed from one against a bound fails on a busy
2-core machine and passes on a fast one: such figures are measured in ``bench/`` scripts. Waiting
is ``tests.waiting.wait_for`` (a bounded poll that fails naming what it waited for), never an
``assert`` on a deadline. Deadlines of the product (zero thrust one period after a link closes,
a command's expiry) are tested on an injected clock.

The rule, per function: a name is clock-derived when it is assigned an expression that reads a
clock or uses a clock-derived name; an ``assert`` with an ordering comparison (``<``, ``<=``,
``>``, ``>=``) that reads a clock or a clock-derived name is reported. The assert's message may use
them (it explains, it does not decide).

Usage: ``python tools/lint_wall_clock.py [PATH ...]`` (default ``tests``); exit 1 with one line per finding.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

CLOCKS = {"monotonic", "perf_counter", "time", "monotonic_ns", "perf_counter_ns", "time_ns"}
ORDER = (ast.Lt, ast.LtE, ast.Gt, ast.GtE)
"""A bound: ``elapsed < 0.5`` is one, ``request == copy`` (a stamp carried along) is not."""


def _reads_clock(node: ast.AST, derived: set[str]) -> bool:
    for sub in ast.walk(node):
        if isinstance(sub, ast.Call) and isinstance(sub.func, ast.Attribute) and sub.func.attr in CLOCKS \
                and isinstance(sub.func.value, ast.Name) and sub.func.value.id == "time":
            return True
        if isinstance(sub, ast.Name) and sub.id in derived:
            return True
    return False


def _targets(node: ast.AST) -> Iterator[str]:
    for sub in ast.walk(node):
        if isinstance(sub, ast.Name):
            yield sub.id


def _pairs(targets: Sequence[ast.expr], value: ast.expr) -> Iterator[tuple[ast.expr, ast.expr]]:
    """Each target with what it is assigned (``a, b = x, y`` pairs ``a`` with ``x``)."""
    for target in targets:
        if isinstance(target, ast.Tuple) and isinstance(value, ast.Tuple) and len(target.elts) == len(value.elts):
            yield from zip(target.elts, value.elts, strict=True)
        else:
            yield target, value


def findings(path: Path) -> Iterator[str]:
    tree = ast.parse(path.read_text(), str(path))
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        derived: set[str] = set()
        body = [n for n in ast.walk(fn) if isinstance(n, ast.stmt)]
        for _ in range(3):  # names derived from derived names, in any order of the statements
            for node in body:
                if isinstance(node, ast.Assign | ast.AugAssign | ast.AnnAssign) and node.value is not None:
                    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                    for target, value in _pairs(targets, node.value):
                        if _reads_clock(value, derived):
                            derived.update(_targets(target))
        for node in body:
            if isinstance(node, ast.Assert) and any(
                    isinstance(c, ast.Compare) and any(isinstance(op, ORDER) for op in c.ops)
                    and _reads_clock(c, derived) for c in ast.walk(node.test)):
                yield f"{path}:{node.lineno}: assert on the wall clock ({ast.unparse(node.test)[:80]})"


def main(argv: list[str]) -> int:
    roots = [Path(a) for a in argv] or [Path("tests")]
    found = [f for root in roots for p in sorted(root.rglob("*.py") if root.is_dir() else [root])
             for f in findings(p)]
    for line in found:
        print(line)
    if found:
        print(f"{len(found)} assertion(s) on the wall clock: measure speed in bench/, wait with "
              "tests.waiting.wait_for, test deadlines on an injected clock", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
