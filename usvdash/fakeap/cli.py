"""``usvdash fake-autopilot``: the fake ArduPilot boat on loopback (MAVLink + MJPEG over HTTP)."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading

from usvdash.errors import ConfigError
from usvdash.presets import scenario_help, sea_help, sea_presets

SUPPORTED_MODES = ("MANUAL", "HOLD", "GUIDED")  # usvdash.fakeap.boat's (not imported: it is heavy)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mavlink", default="udpin:127.0.0.1:14550",
                        help="where to listen for the ground station (pymavlink; port 0: any free)")
    parser.add_argument("--http-host", default="127.0.0.1", help="MJPEG/truth server address")
    parser.add_argument("--http-port", type=int, default=8090, help="MJPEG/truth port (0: any free)")
    parser.add_argument("--scenario", help=f"target scenario: {scenario_help()}")
    parser.add_argument("--sea", choices=sea_presets(), metavar="PRESET", help=sea_help())
    parser.add_argument("--seed", type=int, default=0, help="the world's and the radio's seed")
    parser.add_argument("--width", type=int, help="camera width in pixels (sim.camera.width_px)")
    parser.add_argument("--height", type=int, help="camera height in pixels")
    parser.add_argument("--fps", type=float, default=15.0, help="camera frames per second")
    parser.add_argument("--loss", type=float, default=0.0,
                        help="fraction of MAVLink packets dropped, each direction (0..1)")
    parser.add_argument("--latency-ms", type=float, default=0.0,
                        help="one-way MAVLink latency added, each direction (ms)")
    parser.add_argument("--refuse-mode", action="append", default=[], choices=SUPPORTED_MODES,
                        help="refuse changes to this mode (MAV_RESULT_DENIED); repeatable")
    parser.add_argument("--gcs-failsafe-s", type=float, default=5.0,
                        help="HOLD after this long without a ground-station heartbeat")
    parser.add_argument("--fence-radius", type=float, default=0.0, metavar="M",
                        help="serve a geofence: a circle of M metres round home (FENCE_TYPE bit 2)")
    parser.add_argument("--fence-box", type=float, default=0.0, metavar="M",
                        help="serve a geofence: a square of half-side M metres round the origin (fence mission)")


def run(args: argparse.Namespace) -> int:
    if not 0.0 <= args.loss < 1.0:  # before the settings load: a bad option is refused at once
        raise ConfigError(f"--loss must be in [0, 1), got {args.loss}")
    if args.latency_ms < 0:
        raise ConfigError(f"--latency-ms must be >= 0, got {args.latency_ms}")
    for name in ("fence_radius", "fence_box"):
        if not getattr(args, name) >= 0:
            raise ConfigError(f"--{name.replace('_', '-')} must be >= 0 m, got {getattr(args, name)}")
    from usvdash.config import load_settings, with_override
    from usvdash.presets import with_sea_preset

    settings = load_settings(getattr(args, "config", None))
    if args.sea is not None:  # the whole preset (waves, wind, visibility, lens), as in serve and sim
        settings = with_sea_preset(settings, args.sea)
    for dotted, value in (("sim.target.scenario", args.scenario),
                          ("sim.camera.width_px", args.width), ("sim.camera.height_px", args.height),
                          ("sim.camera.fps", args.fps)):
        if value is not None:
            settings = with_override(settings, dotted, value)
    from usvdash.fakeap.fence import FakeFence
    from usvdash.fakeap.http import make_http_server
    from usvdash.fakeap.server import FakeAutopilot, FakeOptions

    options = FakeOptions(mavlink=args.mavlink, http_host=args.http_host, http_port=args.http_port,
                          loss=args.loss, latency_s=args.latency_ms / 1000.0, seed=args.seed,
                          fps=args.fps, refuse_modes=tuple(args.refuse_mode),
                          gcs_failsafe_s=args.gcs_failsafe_s,
                          fence=fence if (fence := FakeFence(args.fence_radius, args.fence_box)).fence_type else None)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    fake = FakeAutopilot(settings, options)
    http = make_http_server(fake, options.http_host, options.http_port)
    fake.start()
    thread = threading.Thread(target=http.serve_forever, name="fakeap-http", daemon=True)
    thread.start()
    host, port = str(http.server_address[0]), int(http.server_address[1])
    print(json.dumps({"mavlink": f"udpout:127.0.0.1:{fake.link.port}",
                      "mjpeg": f"http://{host}:{port}/stream.mjpg",
                      "truth": f"http://{host}:{port}/truth"}), flush=True)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
    done.wait()
    http.stop_streams.set()  # type: ignore[attr-defined]
    http.shutdown()
    fake.close()
    return 0
