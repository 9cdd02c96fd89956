"""The user-space delay line (``DelayedLink``) that the video bench uses where the kernel has no
``sch_netem``: each way is delayed at least as asked and shaped to the asked rate, with packets in
order. Only lower bounds on time are checked (a loaded machine can only add to them)."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time

import pytest

from .netlink import DelayedLink, LinkUnavailable

PEER = """
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.settimeout(5)
rtts = []
for i in range(5):
    t = time.monotonic()
    s.sendto(b"x%d" % i, (sys.argv[1], int(sys.argv[2])))
    s.recvfrom(2000)
    rtts.append(time.monotonic() - t)
for i in range(150):
    s.sendto(b"y%04d" % i + b"." * 995, (sys.argv[1], int(sys.argv[2])))
print(min(rtts))
"""


def test_each_way_is_delayed_and_shaped_and_kept_in_order() -> None:
    try:
        link = DelayedLink.create(rate="1mbit", delay_ms=100)
    except LinkUnavailable as exc:
        pytest.skip(f"no delay line on this machine: {exc}")
    server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    got: list[tuple[float, bytes]] = []

    def echo() -> None:
        server.settimeout(5)
        try:
            while len(got) < 155:
                data, addr = server.recvfrom(2000)
                got.append((time.monotonic(), data))
                if data.startswith(b"x"):
                    server.sendto(data, addr)
        except TimeoutError:
            pass

    try:
        server.bind((link.host_ip, 0))
        thread = threading.Thread(target=echo)
        thread.start()
        done = subprocess.run([*link.exec_prefix(), sys.executable, "-c", PEER, link.host_ip,
                               str(server.getsockname()[1])], capture_output=True, text=True, timeout=60)
        thread.join(10)
    finally:
        server.close()
        link.remove()
    assert done.returncode == 0, done.stderr
    assert float(done.stdout) >= 0.199  # 100 ms each way, at least
    bulk = [(t, d) for t, d in got if d.startswith(b"y")]
    assert [d[:5] for _, d in bulk] == [b"y%04d" % i for i in range(150)]  # all there, in order
    span_s = bulk[-1][0] - bulk[0][0]
    assert span_s >= 149 * 1000 * 8 / 1.15e6  # 150 kB could not pass faster than ~1 Mbit/s
