"""Every ``bench/...py`` command that README.md and docs/*.md name exists and its parser accepts it.

A figure in the docs names the command that gives it; when a script is renamed or loses a flag, the
command (and the figure) stops being reproducible without anyone noticing. Each script is run in a
child process with ``ArgumentParser.parse_args`` replaced: the script's own parser, as built by its
``main``, parses each documented command, then the child stops before any work. Scripts without a
parser must be named without arguments. Also: the bench scripts' page code is functions, never the
bare expression strings the page's CSP (no eval) stops Playwright from re-running.
"""

from __future__ import annotations

import ast
import json
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.S | re.M)
SPAN = re.compile(r"`([^`\n]+(?:\n[^`\n]+)*)`")  # a code span may wrap onto the next lines
COMMAND = re.compile(r"(?<![\w/.])bench/(\w+\.py)\b([^\n]*)")
PAGE_CALLS = {"evaluate", "evaluate_handle", "wait_for_function"}
FUNCTION = re.compile(r"\s*(\(|async\b|function\b|\w+\s*=>)")
STOP = {"#", "|", "&&", ";", ">", "2>"}  # a comment, a pipe or a redirection ends the command

# Run in the child: capture the parser the script builds, parse each command with it, report, stop.
PARSE_IN_CHILD = r"""
import argparse, json, os, runpy, sys
path, argvs = sys.argv[1], json.loads(sys.argv[2])
sys.argv = [path]
sys.path.insert(0, os.path.dirname(os.path.abspath(path)))  # as `python bench/x.py` has it

class Parsed(BaseException):
    pass

class Refused(Exception):
    pass

def refuse(message):
    raise Refused(message)

def capture(self, *args, **kwargs):
    argparse.ArgumentParser.parse_args, argparse.ArgumentParser.parse_known_args = originals
    self.error = refuse
    report = []
    for argv in argvs:
        flags = [t.split("=", 1)[0] for t in argv if t.startswith("--")]
        unknown = [f for f in flags if f not in self._option_string_actions]
        if unknown:
            report.append(f"unknown flag(s) {' '.join(unknown)}")
            continue
        if not argv and any(a.required for a in self._actions):
            report.append(None)  # a bare mention of a script that needs arguments: its flags only
            continue
        try:
            self.parse_args(argv)
            report.append(None)
        except Refused as exc:
            report.append(str(exc))
    print(json.dumps(report))
    raise Parsed

originals = argparse.ArgumentParser.parse_args, argparse.ArgumentParser.parse_known_args
argparse.ArgumentParser.parse_args = capture
argparse.ArgumentParser.parse_known_args = capture
try:
    runpy.run_path(path, run_name="__main__")
except Parsed:
    sys.exit(0)
sys.exit("the script never called parse_args()")
"""


def commands_in(text: str) -> list[tuple[str, list[str]]]:
    """``(script, argv)`` of every ``bench/NAME.py ...`` in the code blocks and code spans of ``text``."""
    found: list[tuple[str, list[str]]] = []
    chunks = [m.group(1).replace("\\\n", " ") for m in FENCE.finditer(text)]
    chunks += [m.group(1).replace("\n", " ") for m in SPAN.finditer(FENCE.sub("", text))]
    for chunk in chunks:
        for m in COMMAND.finditer(chunk):
            argv: list[str] = []
            try:
                tokens = shlex.split(m.group(2))
            except ValueError:  # an unbalanced quote in the prose after the command
                tokens = m.group(2).split()
            for token in tokens:
                if token in STOP or token.startswith("#"):
                    break
                argv.append(token.strip("[]"))
            found.append((m.group(1), [t for t in argv if t]))
    return found


def documented() -> dict[str, list[tuple[str, list[str]]]]:
    """Per script: ``(where, argv)`` of each command naming it in README.md and docs/*.md."""
    out: dict[str, list[tuple[str, list[str]]]] = {}
    for doc in DOCS:
        for script, argv in commands_in(doc.read_text()):
            out.setdefault(script, []).append((doc.relative_to(ROOT).as_posix(), argv))
    return out


@cache
def parse_report(script: str, argvs: tuple[tuple[str, ...], ...]) -> tuple[str | None, ...]:
    """Per argv: None if the script's parser takes it, else why not (one child process per script)."""
    path = ROOT / "bench" / script
    if not any(argvs):  # only bare mentions: the script exists, which is all they claim
        return tuple(None for _ in argvs)
    if "ArgumentParser" not in path.read_text():
        return tuple(None if not argv else f"takes no arguments, given {' '.join(argv)}" for argv in argvs)
    run = subprocess.run([sys.executable, "-c", PARSE_IN_CHILD, str(path), json.dumps(argvs)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    if run.returncode != 0:
        raise AssertionError(f"bench/{script}: could not check its parser: {run.stderr.strip()[-800:]}")
    return tuple(json.loads(run.stdout.strip().splitlines()[-1]))


def test_commands_are_found_in_blocks_and_spans() -> None:
    text = ("see `usvdash/bench/metrics.py` and `python3 bench/a.py --x 1`\n"
            "```bash\npython3 bench/b.py --y 2 \\\n  --z  # comment --no\nbench/c.py > out.json\n```\n"
            "`python3 bench/d.py\nDIR [--w 3]` and bench/e.py outside code\n")
    assert commands_in(text) == [("b.py", ["--y", "2", "--z"]), ("c.py", []),
                                 ("a.py", ["--x", "1"]), ("d.py", ["DIR", "--w", "3"])]


def test_the_check_refuses_an_unknown_flag_and_a_bad_value() -> None:
    report = parse_report("bench_controllers.py", (("--steps", "10"), ("--stpes", "10"), ("--steps", "many")))
    assert report[0] is None
    assert report[1] is not None and "--stpes" in report[1]
    assert report[2] is not None and "--steps" in report[2] and "many" in report[2]


def test_every_documented_bench_command_runs_its_parser() -> None:
    docs = documented()
    assert len(docs) >= 10, f"found commands for only {sorted(docs)}: is the pattern still right?"
    missing = [f"{where}: bench/{script}" for script, uses in docs.items() for where, _ in uses
               if not (ROOT / "bench" / script).is_file()]
    assert not missing, f"named but not in bench/: {missing}"
    with ThreadPoolExecutor(max_workers=4) as pool:
        reports = dict(zip(docs, pool.map(lambda s: parse_report(s, tuple(tuple(a) for _, a in docs[s])), docs),
                           strict=True))
    refused = [f"{where}: bench/{script} {' '.join(argv)}: {why}"
               for script, uses in docs.items() for (where, argv), why in zip(uses, reports[script], strict=True)
               if why]
    assert not refused, "documented bench commands the scripts refuse:\n" + "\n".join(refused)


def bare_page_scripts(source: str) -> list[str]:
    """Each string literal passed to a Playwright evaluate/wait_for_function that is not a function."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr in PAGE_CALLS and node.args and isinstance(node.args[0], ast.Constant)
                and isinstance(node.args[0].value, str) and not FUNCTION.match(node.args[0].value)):
            out.append(f"line {node.lineno}: {node.args[0].value[:60]!r}")
    return out


def test_bare_page_scripts_are_found() -> None:
    source = 'page.evaluate("() => 1")\npage.wait_for_function("window.x > 1")\nlocator.evaluate("(e) => e.id")\n'
    assert bare_page_scripts(source) == ["line 2: 'window.x > 1'"]


def test_bench_page_scripts_are_functions() -> None:
    sources = {p.name: p.read_text() for p in sorted((ROOT / "bench").glob("*.py"))}
    assert sum(s.count("wait_for_function(") for s in sources.values()) >= 3  # the pattern still applies
    bare = {name: found for name, s in sources.items() if (found := bare_page_scripts(s))}
    assert not bare, f"bare expressions (the page's CSP forbids eval; write '() => ...'): {bare}"
