"""Start ``usvdash fake-autopilot`` as a child process and talk to its HTTP side.

For tests, demos and ``bench/fake_autopilot_follow.py``: the fake boat runs in its own process
(its ``World`` never enters the caller's), and the caller reads ground truth and injects link
faults over HTTP on 127.0.0.1.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import urllib.request
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


@dataclass
class FakeAutopilotProcess:
    """A running fake autopilot: its MAVLink connection string for us, its MJPEG URL, its HTTP base."""

    process: subprocess.Popen[str]
    mavlink: str
    mjpeg: str
    base_url: str

    def truth(self) -> dict[str, Any]:
        return self._get("/truth")

    def log(self) -> dict[str, list[Any]]:
        return self._get("/log")

    def control(self, **faults: Any) -> dict[str, Any]:
        """Inject link faults: ``silent``, ``loss``, ``latency_s``, ``refuse_modes``."""
        req = urllib.request.Request(self.base_url + "/control", data=json.dumps(faults).encode(),
                                     headers={"Content-Type": "application/json"}, method="POST")
        with urllib.request.urlopen(req, timeout=5.0) as r:
            return dict(json.load(r))

    def _get(self, path: str) -> Any:
        with urllib.request.urlopen(self.base_url + path, timeout=5.0) as r:
            return json.load(r)

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)
        if self.process.stdout is not None:
            self.process.stdout.close()

    def __enter__(self) -> FakeAutopilotProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def spawn(args: Sequence[str] = (), *, python: str = sys.executable) -> FakeAutopilotProcess:
    """``usvdash fake-autopilot`` on free loopback ports with ``args`` added; waits until it is up."""
    cmd = [python, "-m", "usvdash.cli", "fake-autopilot", "--mavlink", "udpin:127.0.0.1:0",
           "--http-port", "0", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if not line:
        proc.wait(timeout=10)
        raise RuntimeError(f"fake autopilot did not start (exit code {proc.returncode})")
    info = json.loads(line)
    base = info["truth"].rsplit("/", 1)[0]
    return FakeAutopilotProcess(proc, info["mavlink"], info["mjpeg"], base)


def follow_figures(log: dict[str, list[Any]], *, standoff_m: float, lock_s: float = 20.0) -> dict[str, float]:
    """The trial's figures from the fake's log, from the first armed GUIDED sample on.

    ``in_view_pct``: samples whose target is not ``out_of_view``; ``rms_range_error_m``: RMS of
    ``range - standoff`` over samples at least ``lock_s`` after arming (the approach excluded,
    as in ``usvdash.trials.metrics``).
    """
    t, rng, vis = log["t_s"], log["range_m"], log["visibility"]
    armed = [i for i, (a, m) in enumerate(zip(log["armed"], log["mode"], strict=True))
             if a and m == "GUIDED"]
    if not armed:
        return {"armed_s": 0.0, "in_view_pct": math.nan, "rms_range_error_m": math.nan}
    i0 = armed[0]
    t0 = t[i0]
    rows = range(i0, len(t))
    in_view = [vis[i] != "out_of_view" for i in rows]
    after = [rng[i] - standoff_m for i in rows if t[i] >= t0 + lock_s]
    return {
        "armed_s": t[-1] - t0,
        "in_view_pct": 100.0 * sum(in_view) / len(in_view),
        "rms_range_error_m": math.sqrt(sum(e * e for e in after) / len(after)) if after else math.nan,
        "lock_samples": float(len(after)),
        "min_range_m": min(rng[i] for i in rows),
    }
