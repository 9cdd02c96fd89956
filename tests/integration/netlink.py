"""A shaped link for tests: a network namespace joined by a veth pair, created and removed here.

The server side of the pair is ``10.213.<n>.1``, the namespace side ``10.213.<n>.2``. Both ends
get ``tc tbf`` at the given rate; the one-way delay uses ``tc netem`` where the kernel has it,
else the caller adds it in user space (``netem`` is then False).
"""

from __future__ import annotations

import contextlib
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


IFF_TUN, IFF_NO_PI, TUNSETIFF = 0x0001, 0x1000, 0x400454CA


def _open_tun(name: str) -> int:
    """A TUN device ``name`` (IP packets, no header) in this thread's network namespace; its fd."""
    import fcntl
    import struct

    fd = os.open("/dev/net/tun", os.O_RDWR)
    try:
        fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH22x", name.encode(), IFF_TUN | IFF_NO_PI))
    except OSError:
        os.close(fd)
        raise
    return fd


@dataclass
class DelayedLink:
    """A network namespace joined by two TUN devices and a thread that holds every packet
    ``delay_ms`` before passing it on: the delay of ``tc netem`` in user space, for kernels without
    ``sch_netem`` (or ``sch_fq``). ``tc tbf`` on each TUN shapes the rate, as on ``ShapedLink``'s veth.

    Same fields as ``ShapedLink`` (``netem`` is True: the delay is applied), so callers take either.
    """

    namespace: str
    host_if: str
    host_ip: str
    ns_ip: str
    netem: bool = True
    delay_ms: int = 100

    @classmethod
    def create(cls, rate: str = "1mbit", delay_ms: int = 100) -> DelayedLink:
        import threading

        from usvdash.sitl.launch import join_network_namespace

        if os.geteuid() != 0 or not shutil.which("ip") or not shutil.which("tc"):
            raise LinkUnavailable("needs root and iproute2 (ip, tc) to make a network namespace")
        if not os.path.exists("/dev/net/tun"):
            raise LinkUnavailable("no /dev/net/tun for the user-space delay")
        pid, n = os.getpid(), os.getpid() % 250 + 1
        link = cls(f"usvdash-delay-{pid}", f"usvth{pid}"[:15], f"10.214.{n}.1", f"10.214.{n}.2",
                   delay_ms=int(delay_ms))
        ns_if = f"usvtn{pid}"[:15]
        done = _run("ip", "netns", "add", link.namespace)
        if done.returncode != 0:
            raise LinkUnavailable(f"'ip netns add' failed: {done.stderr.strip()}")
        fds: dict[str, int] = {}
        try:
            fds["host"] = _open_tun(link.host_if)
            errors: list[BaseException] = []

            def _inside() -> None:  # setns moves only this thread; the fd outlives it
                try:
                    ns_fd = os.open(f"/run/netns/{link.namespace}", os.O_RDONLY)
                    join_network_namespace(ns_fd)
                    os.close(ns_fd)
                    fds["ns"] = _open_tun(ns_if)
                except BaseException as exc:  # reported to the caller below
                    errors.append(exc)

            thread = threading.Thread(target=_inside)
            thread.start()
            thread.join(10)
            if errors or "ns" not in fds:
                raise LinkUnavailable(f"TUN in the namespace: {errors[0] if errors else 'timed out'}")
            ns = ("ip", "netns", "exec", link.namespace)
            steps = [
                ("ip", "addr", "add", link.host_ip, "peer", link.ns_ip, "dev", link.host_if),
                ("ip", "link", "set", link.host_if, "up"),
                (*ns, "ip", "addr", "add", link.ns_ip, "peer", link.host_ip, "dev", ns_if),
                (*ns, "ip", "link", "set", ns_if, "up"),
                (*ns, "ip", "link", "set", "lo", "up"),
                ("tc", "qdisc", "add", "dev", link.host_if, "root", "tbf", "rate", rate, "burst", "10kb",
                 "latency", "400ms"),
                (*ns, "tc", "qdisc", "add", "dev", ns_if, "root", "tbf", "rate", rate, "burst", "10kb",
                 "latency", "400ms"),
            ]
            for step in steps:
                done = _run(*step)
                if done.returncode != 0:
                    raise LinkUnavailable(f"'{' '.join(step)}' failed: {done.stderr.strip()}")
        except Exception as exc:
            for fd in fds.values():
                os.close(fd)
            _run("ip", "netns", "del", link.namespace)
            if isinstance(exc, OSError):  # no TUN allowed here (a container without NET_ADMIN on it)
                raise LinkUnavailable(f"TUN device: {exc}") from exc
            raise
        link._start(fds["host"], fds["ns"])
        return link

    def _start(self, host_fd: int, ns_fd: int) -> None:
        import threading

        self._fds = (host_fd, ns_fd)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._relay, name="delay-line", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        """Each packet read from one TUN is written to the other ``delay_ms`` later, in order."""
        import heapq
        import itertools
        import select
        import time

        host_fd, ns_fd = self._fds
        other = {host_fd: ns_fd, ns_fd: host_fd}
        due: list[tuple[float, int, int, bytes]] = []
        order = itertools.count()
        delay_s = self.delay_ms / 1000.0
        while not self._stop.is_set():
            now = time.monotonic()
            while due and due[0][0] <= now:
                _, _, fd, packet = heapq.heappop(due)
                with contextlib.suppress(OSError):  # the device went down: lost, as on a wire
                    os.write(fd, packet)
            wait_s = min(0.05, max(0.0, due[0][0] - now)) if due else 0.05
            ready, _, _ = select.select([host_fd, ns_fd], [], [], wait_s)
            arrived = time.monotonic()
            for fd in ready:
                try:
                    packet = os.read(fd, 65536)
                except OSError:
                    continue
                heapq.heappush(due, (arrived + delay_s, next(order), other[fd], packet))

    def exec_prefix(self) -> list[str]:
        return ["ip", "netns", "exec", self.namespace]

    def remove(self) -> None:
        stop = getattr(self, "_stop", None)
        if stop is not None:
            stop.set()
            self._thread.join(2)
            for fd in self._fds:
                os.close(fd)
        _run("ip", "netns", "del", self.namespace)
