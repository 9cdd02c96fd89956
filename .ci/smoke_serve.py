"""Start ``usvdash serve`` as a newcomer would, check it answers, stop it; exit 0 only if all held.

Standard library only: it runs in a venv that has the base install and nothing else.
Usage: python smoke_serve.py PATH/TO/usvdash
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from typing import Any

START_TIMEOUT_S = 90.0
STOP_TIMEOUT_S = 15.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def get(url: str, token: str | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"} if token else {})
    with urllib.request.urlopen(req, timeout=5) as resp:
        return resp.status, resp.read()


def main(usvdash: str) -> int:
    helped = subprocess.run([usvdash, "serve", "--help"], check=False, capture_output=True, text=True,
                            timeout=60)
    if helped.returncode != 0 or "--host" not in helped.stdout or "--sea" not in helped.stdout:
        print(f"smoke: FAILED: `usvdash serve --help` lists no options:\n{helped.stdout}{helped.stderr}")
        return 1
    print("smoke: usvdash serve --help lists its options")
    port, viser_port = free_port(), free_port()
    env = dict(os.environ, USVDASH_API__VISER_PORT=str(viser_port))
    with tempfile.TemporaryFile() as log:
        return _run(usvdash, port, env, log)


def _run(usvdash: str, port: int, env: dict[str, str], log: Any) -> int:
    proc = subprocess.Popen([usvdash, "serve", "--port", str(port)], stdout=log, stderr=subprocess.STDOUT, env=env)
    base = f"http://127.0.0.1:{port}"
    failures: list[str] = []
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if proc.poll() is not None:
                failures.append(f"usvdash serve exited with {proc.returncode} before answering")
                break
            try:
                code, body = get(base + "/api/health")
                health = json.loads(body)
                print(f"smoke: /api/health -> {code} {health}")
                if code != 200 or not health.get("ok"):
                    failures.append(f"/api/health answered {code} {health}")
                break
            except OSError:
                if time.monotonic() > deadline:
                    failures.append(f"no answer on {base} after {START_TIMEOUT_S:.0f} s")
                    break
                time.sleep(0.3)
        if not failures:
            code, body = get(base + "/")
            print(f"smoke: / -> {code}, {len(body)} bytes")
            if code != 200 or b"E-STOP" not in body:
                failures.append(f"/ answered {code} without the page")
            log.seek(0)
            printed = log.read().decode(errors="replace")
            token = next((ln.split(":", 1)[1].strip() for ln in printed.splitlines()
                          if ln.strip().startswith("operator token:")), None)
            if token is None:
                failures.append("serve printed no operator token")
            else:
                status = json.loads(get(base + "/api/status", token)[1])
                print(f"smoke: tracker {status['tracker']}, mode {status['mode']}")
                if status["tracker"] != "nanotrack":
                    failures.append(f"started with tracker {status['tracker']}, not the packaged nanotrack")
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)  # what Ctrl-C does
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
                failures.append(f"did not stop within {STOP_TIMEOUT_S:.0f} s of SIGINT")
        log.seek(0)
        output = log.read().decode(errors="replace")
    if proc.returncode != 0 and not failures:
        failures.append(f"exit code {proc.returncode} after SIGINT, not 0")
    with socket.socket() as s:
        # As a restarted server would bind: SO_REUSEADDR lets the old connections' TIME_WAIT be.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError as exc:
            failures.append(f"port {port} still taken after stop: {exc}")
    if failures:
        print("smoke: FAILED:\n  " + "\n  ".join(failures) + "\n--- serve output ---\n" + output[-4000:])
        return 1
    print(f"smoke: ok (serve started, answered, stopped with exit code {proc.returncode})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
