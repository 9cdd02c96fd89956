"""ArduPilot Rover SITL started by its ``rover.sh`` and joined: the autopilot for ``--world sitl``.

``rover.sh start DIR`` runs SITL in a network namespace that has only its own loopback; this
process's main thread then joins that namespace (``setns``), so every socket it opens from then
on reaches SITL's ``127.0.0.1``, and goes back on ``stop()``. That needs root, like ``rover.sh``.
Without ``--sitl-dir``, start SITL yourself and run usvdash inside it (``rover.sh exec DIR ...``).

``HULLS`` are the two motorboat models it runs (``--sitl-model``; the one-rudder ``motorboat`` by
default, the model on which Rover's steering and SITL's physics agree astern). Each hull's
``.parm`` (beside this module, loaded after the model's own defaults) turns SITL's weather off
(the motorboat model's defaults blow 3 m/s of wind and make waves), so a ``calm`` scene is calm
for the boat too, and tunes the autopilot's cruise point and turn-rate loop for that hull (what a
real boat's tuning does; docs/hardware.md); ``--sitl-params`` replaces it.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path

from usvdash.errors import ConfigError

CLONE_NEWNET = 0x40000000


@dataclass(frozen=True)
class SitlHull:
    """One of SITL's motorboat models and what usvdash loads and asks of it.

    ``params`` (ArduPilot's ``.parm`` format beside this module, the reasons in its comments) is
    loaded last: no wind, waves or tide, the cruise point of the model and its turn-rate loop.
    ``astern_turns``: Rover's mixer turns the right way astern on this hull. On ``motorboat`` (one
    rudder) Rover reverses the steering when the boat backs, as a rudder needs; on
    ``motorboat-skid`` SITL's hull also turns like a rudder boat (reversed astern), but Rover's
    skid-steer mixer does not reverse (twin thrusters need no reversing), so astern its turn-rate
    loop runs away and usvdash keeps that hull's turns ahead (``WayOnActuator``).
    """

    model: str
    params: Path
    astern_turns: bool


HULLS: dict[str, SitlHull] = {
    "motorboat-skid": SitlHull("motorboat-skid", Path(__file__).with_name("motorboat-skid.parm"), False),
    "motorboat": SitlHull("motorboat", Path(__file__).with_name("motorboat-rudder.parm"), True),
}
"""The SITL models ``--sitl-model`` offers (``rover.sh --model``)."""
DEFAULT_HULL = "motorboat"
"""``--sitl-model``'s default: the hull that can back off from a target coming at it."""
NEEDED = ("ardurover", "params", "rover.sh")
"""What a SITL folder holds (the binary, its parameter files, the launcher)."""


def check_sitl_dir(folder: Path) -> Path:
    """The folder, resolved; ConfigError naming what is missing."""
    folder = folder.expanduser().resolve()
    missing = [n for n in NEEDED if not (folder / n).exists()]
    if missing:
        raise ConfigError(f"--sitl-dir {folder}: missing {', '.join(missing)} (a folder with ardurover,"
                          " params/ and rover.sh; docs/hardware.md)")
    return folder


def join_network_namespace(fd: int) -> None:
    """``setns(2)`` of the calling thread into the network namespace open as ``fd``."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"setns: {os.strerror(err)}")


class SitlProcess:
    """One SITL in ``state_dir`` (a fresh autopilot when that folder is new), joined until ``stop``."""

    def __init__(self, folder: Path, state_dir: Path, *, speedup: float = 1.0,
                 params: Path | None = None, model: str = DEFAULT_HULL) -> None:
        if os.geteuid() != 0:
            raise ConfigError("--sitl-dir needs root (rover.sh runs SITL in a network namespace);"
                              " or start SITL yourself and run usvdash with rover.sh exec")
        self.folder, self.dir, self.speedup = check_sitl_dir(folder), state_dir, float(speedup)
        self.params = params  # an extra .parm file, loaded after the model's defaults
        self.model = model  # rover.sh --model
        self._home_fd: int | None = None
        self._ns_fd: int | None = None

    def start(self, timeout_s: float = 30.0) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        extra = ["--params", str(self.params)] if self.params is not None else []
        out = subprocess.run([str(self.folder / "rover.sh"), "start", str(self.dir), "--speedup",
                              f"{self.speedup:g}", "--model", self.model, *extra], capture_output=True, text=True,
                             timeout=timeout_s, check=False)
        if out.returncode != 0:
            raise ConfigError(f"rover.sh start failed: {out.stderr.strip() or out.stdout.strip()}")
        self._home_fd = os.open(f"/proc/self/task/{threading.get_native_id()}/ns/net", os.O_RDONLY)
        ns_pid = int((self.dir / "ns.pid").read_text())
        self._ns_fd = os.open(f"/proc/{ns_pid}/ns/net", os.O_RDONLY)
        join_network_namespace(self._ns_fd)

    def stop(self) -> None:
        """Stop SITL and take this thread back to its own namespace (safe to call twice)."""
        try:
            subprocess.run([str(self.folder / "rover.sh"), "stop", str(self.dir)], capture_output=True,
                           timeout=20, check=False)
        finally:
            if self._home_fd is not None:
                join_network_namespace(self._home_fd)
            for fd in (self._ns_fd, self._home_fd):
                if fd is not None:
                    os.close(fd)
            self._ns_fd = self._home_fd = None

    def __enter__(self) -> SitlProcess:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


__all__ = ["DEFAULT_HULL", "HULLS", "SitlHull", "SitlProcess", "check_sitl_dir"]
