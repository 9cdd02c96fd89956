"""Time every command's ``--help`` and argument errors in fresh processes; prints JSON (median of N runs).

    python bench/bench_cli_startup.py [--runs 5]

Issue 26 asks for < 1 s each; the machine and its load are printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

from usvdash.cli import COMMANDS

HELP = (["--help"], *([name, "--help"] for name in COMMANDS), ["dataset", "synth", "--help"])
"""Every command's --help."""
ERRORS = (["serve", "--tracker", "nope"], ["serve", "--sea", "choppy"], ["sim", "--sea", "choppy", "--out", "o"],
          ["dataset", "synth", "--sea", "choppy", "--out", "o"], ["trial", "--sea", "hurricane"],
          ["identify", "--log-step", "a.csv"], ["fake-autopilot", "--loss", "2"],
          ["export", "missing.mcap", "--out", "o"], ["replay", "missing.mcap"])
"""Argument errors of the commands whose run() loads heavy code (a sample; the test covers more)."""
CASES = (*HELP, *ERRORS)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    if not 1 <= args.runs <= 100:
        parser.error(f"--runs must be in 1..100, got {args.runs}")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:  # the error cases name files that must not exist
        for case in CASES:
            times = []
            for _ in range(args.runs):
                t0 = time.perf_counter()
                done = subprocess.run([sys.executable, "-m", "usvdash", *case], capture_output=True,
                                      timeout=120, cwd=tmp)
                times.append(time.perf_counter() - t0)
            rows[" ".join(case)] = {"median_s": round(statistics.median(times), 3),
                                    "max_s": round(max(times), 3), "exit": done.returncode}
    python_s = []
    for _ in range(args.runs):  # the interpreter alone, to read the figures against
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], capture_output=True, timeout=120)
        python_s.append(time.perf_counter() - t0)
    slowest = max(rows, key=lambda k: rows[k]["median_s"])
    print(json.dumps({"machine": {"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0],
                                  "python": platform.python_version(), "platform": platform.platform()},
                      "runs": args.runs, "python_alone_median_s": round(statistics.median(python_s), 3),
                      "slowest": {"case": slowest, **rows[slowest]}, "usvdash": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
