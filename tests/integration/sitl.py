"""ArduPilot Rover SITL for the tests: started by its ``rover.sh``, joined, frozen, restarted.

``rover.sh start`` runs SITL in a network namespace that has only its own loopback. The test
process joins that namespace with ``setns`` (its main thread, so every socket and thread it makes
from then on, uvicorn and the MAVLink links included, lives there) and goes back on ``close()``.
Holding the namespace's file open keeps it while SITL is stopped and started again in it, which
is how a test restarts the autopilot under a link that stays open (``rover.sh stop`` and
``start`` would make a new namespace).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import NoReturn

import pytest

from usvdash.sitl.launch import join_network_namespace

DEFAULT_SITL_DIR = Path(__file__).resolve().parents[2] / ".." / "shared" / "sitl"
MODEL, HOME = "motorboat-skid", "51.5,-0.1,0,0"  # rover.sh's defaults


def sitl_dir() -> Path:
    """USVDASH_SITL_DIR, or the ``shared/sitl`` folder beside the checkout; skips when absent."""
    folder = Path(os.environ.get("USVDASH_SITL_DIR", str(DEFAULT_SITL_DIR))).resolve()
    missing = [n for n in ("ardurover", "params", "rover.sh") if not (folder / n).exists()]
    if missing:
        _skip(f"ArduPilot Rover SITL not found at {folder}: set USVDASH_SITL_DIR to a folder "
              "with ardurover, params/ and rover.sh (see docs/hardware.md)")
    if os.geteuid() != 0 or shutil.which("nsenter") is None or shutil.which("unshare") is None:
        _skip("ArduPilot Rover SITL needs root, unshare and nsenter (rover.sh runs it in a "
              "network namespace of its own)")
    return folder


def _skip(reason: str) -> NoReturn:
    """Skip, or fail where the run asked for the shared files (USVDASH_REQUIRE_SHARED, CI's step)."""
    if os.environ.get("USVDASH_REQUIRE_SHARED"):
        pytest.fail(reason)
    pytest.skip(reason)


class Sitl:
    """One SITL autopilot in its own namespace, which this process joins until ``close()``."""

    def __init__(self, folder: Path, state_dir: Path) -> None:
        self.folder, self.dir = folder, state_dir
        self.rover_sh = str(folder / "rover.sh")
        # setns moves one thread: remember this one's namespace to come back to
        self._home_fd = os.open(f"/proc/self/task/{threading.get_native_id()}/ns/net", os.O_RDONLY)
        self._ns_fd: int | None = None
        self._own: subprocess.Popen[bytes] | None = None

    def start(self, timeout_s: float = 30.0) -> None:
        out = subprocess.run([self.rover_sh, "start", str(self.dir)], capture_output=True, text=True,
                             timeout=timeout_s, check=False)
        if out.returncode != 0:
            raise RuntimeError(f"rover.sh start failed: {out.stderr.strip()}")
        ns_pid = int((self.dir / "ns.pid").read_text())
        self._ns_fd = os.open(f"/proc/{ns_pid}/ns/net", os.O_RDONLY)
        join_network_namespace(self._ns_fd)

    @property
    def pid(self) -> int:
        """The running autopilot's process id."""
        if self._own is not None:
            return self._own.pid
        return int((self.dir / "sitl.pid").read_text())

    def signal(self, sig: int) -> None:
        os.kill(self.pid, sig)

    def kill_autopilot(self, timeout_s: float = 10.0) -> None:
        """Stop the autopilot only; the namespace stays (this process holds it)."""
        pid = self.pid
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGCONT)
            os.kill(pid, signal.SIGTERM)
        if self._own is not None:
            self._own.wait(timeout=timeout_s)
            self._own = None
            return
        deadline = time.monotonic() + timeout_s
        while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
            time.sleep(0.05)

    def start_autopilot_here(self) -> None:
        """SITL again, in the same namespace and state folder, as ``rover.sh`` starts it."""
        p = self.folder / "params"
        defaults = ",".join(str(p / n) for n in ("rover.parm", "motorboat.parm", "rover-skid.parm"))
        log = open(self.dir / "sitl-restarted.out", "ab")  # noqa: SIM115 - closed by the child's exit
        self._own = subprocess.Popen(
            [str(self.folder / "ardurover"), "--model", MODEL, "--speedup", "1", "--defaults", defaults,
             "-I0", "--home", HOME], cwd=self.dir, stdin=subprocess.DEVNULL, stdout=log,
            stderr=subprocess.STDOUT)
        log.close()

    def close(self) -> None:
        """Stop SITL (``rover.sh stop``) and take this thread back to its own namespace."""
        try:
            if self._own is not None:
                self.kill_autopilot()
            subprocess.run([self.rover_sh, "stop", str(self.dir)], capture_output=True, timeout=20,
                           check=False)
        finally:
            join_network_namespace(self._home_fd)
            for fd in (self._ns_fd, self._home_fd):
                if fd is not None:
                    os.close(fd)
            self._ns_fd = None
