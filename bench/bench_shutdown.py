"""How long ``usvdash serve`` takes to exit after SIGINT or SIGTERM, with an operator's control link open.

The bound is ARCHITECTURE's 2 s (signal -> stop accepting -> zero thrust -> close the recording ->
exit). The tests check that the stop is clean (exit 0, the recording complete, the last thrust
zero, no stage left behind); its duration on this machine is measured here.

Usage:
    python bench/bench_shutdown.py --runs 5
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import tempfile
import time
from pathlib import Path

import httpx
from serving import OPERATOR_TOKEN, free_port, start_server  # bench/serving.py (scripts run from this folder)
from websockets.sync.client import connect

BOUND_S = 2.0


def one_stop(sig: signal.Signals, folder: Path, record: bool) -> float:
    port = free_port()
    env = {"USVDASH_RECORDING__ENABLED": "true" if record else "false",
           "USVDASH_RECORDING__FOLDER": str(folder / "rec")}
    proc = start_server(port, folder / f"serve-{port}.log", env=env)
    headers = {"Authorization": f"Bearer {OPERATOR_TOKEN}"}
    try:
        assert httpx.post(f"http://127.0.0.1:{port}/api/lease", headers=headers, timeout=5).status_code == 200
        with connect(f"ws://127.0.0.1:{port}/ws/control", additional_headers=headers):
            time.sleep(1.0)  # the link open and heartbeating while the signal comes
            t0 = time.monotonic()
            proc.send_signal(sig)
            proc.wait(timeout=30)
            stop_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    if proc.returncode != 0:
        raise SystemExit(f"serve exited {proc.returncode}:\n{(folder / f'serve-{port}.log').read_text()[-2000:]}")
    return stop_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5, help="stops per signal")
    parser.add_argument("--no-record", action="store_true", help="serve without a recording to close")
    args = parser.parse_args()
    out: dict[str, object] = {"machine": {"cpus": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2),
                                          "python": platform.python_version()},
                              "bound_s": BOUND_S, "recording": not args.no_record}
    with tempfile.TemporaryDirectory() as tmp:
        for sig in (signal.SIGINT, signal.SIGTERM):
            stops = [one_stop(sig, Path(tmp), not args.no_record) for _ in range(args.runs)]
            out[sig.name] = {"runs": len(stops), "stop_s_median": round(statistics.median(stops), 3),
                             "stop_s_max": round(max(stops), 3),
                             "within_bound": sum(s < BOUND_S for s in stops)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
