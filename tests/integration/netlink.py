"""A shaped link for tests: a network namespace joined by a veth pair, created and removed here.

The server side of the pair is ``10.213.<n>.1``, the namespace side ``10.213.<n>.2``. Both ends
get ``tc tbf`` at the given rate; the one-way delay uses ``tc netem`` where the kernel has it,
else the caller adds it in user space (``netem`` is then False).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass


class LinkUnavailable(Exception):
    """Namespaces, veth or tc are not allowed here; the message says which step failed."""


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=20, check=False)


@dataclass
class ShapedLink:
    namespace: str
    host_if: str
    host_ip: str
    ns_ip: str
    netem: bool

    @classmethod
    def create(cls, rate: str = "1mbit", delay_ms: int = 100) -> ShapedLink:
        if os.geteuid() != 0 or not shutil.which("ip") or not shutil.which("tc"):
            raise LinkUnavailable("needs root and iproute2 (ip, tc) to make a network namespace")
        n = os.getpid() % 250 + 1
        ns, host_if, ns_if = f"usvdash-slow-{os.getpid()}", f"usvh{os.getpid()}"[:15], f"usvn{os.getpid()}"[:15]
        link = cls(ns, host_if, f"10.213.{n}.1", f"10.213.{n}.2", netem=False)
        steps = [
            ("ip", "netns", "add", ns),
            ("ip", "link", "add", host_if, "type", "veth", "peer", "name", ns_if),
            ("ip", "link", "set", ns_if, "netns", ns),
            ("ip", "addr", "add", f"{link.host_ip}/30", "dev", host_if),
            ("ip", "link", "set", host_if, "up"),
            ("ip", "netns", "exec", ns, "ip", "addr", "add", f"{link.ns_ip}/30", "dev", ns_if),
            ("ip", "netns", "exec", ns, "ip", "link", "set", ns_if, "up"),
            ("ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up"),
        ]
        try:
            for step in steps:
                done = _run(*step)
                if done.returncode != 0:
                    raise LinkUnavailable(f"'{' '.join(step)}' failed: {done.stderr.strip()}")
            for prefix, dev in (((), host_if), (("ip", "netns", "exec", ns), ns_if)):
                tbf = (*prefix, "tc", "qdisc", "add", "dev", dev, "root", "handle", "1:", "tbf",
                       "rate", rate, "burst", "10kb", "latency", "400ms")
                done = _run(*tbf)
                if done.returncode != 0:
                    raise LinkUnavailable(f"'{' '.join(tbf)}' failed: {done.stderr.strip()}")
                netem = _run(*prefix, "tc", "qdisc", "add", "dev", dev, "parent", "1:1", "handle", "10:",
                             "netem", "delay", f"{delay_ms}ms")
                link.netem = netem.returncode == 0
        except Exception:
            link.remove()
            raise
        return link

    def exec_prefix(self) -> list[str]:
        return ["ip", "netns", "exec", self.namespace]

    def remove(self) -> None:
        """Deleting the namespace deletes its veth end, which deletes the pair."""
        _run("ip", "netns", "del", self.namespace)
        _run("ip", "link", "del", self.host_if)
