"""``usvdash serve``: the operator dashboard on uvicorn, default world = the embedded simulator."""

from __future__ import annotations

import argparse
import importlib.util
import ipaddress
import logging
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from usvdash.errors import ConfigError
from usvdash.presets import scenario_help, sea_presets

if TYPE_CHECKING:  # the app, uvicorn and the settings load in run(): --help and bad options stay fast
    from usvdash.api.auth import Authenticator
    from usvdash.config import Settings

FALLBACK_TRACKER = "csrt"
"""Needs no model file: the dashboard still starts when the default tracker's files are missing."""

SCENARIO_HELP = "target scenario: " + scenario_help()
"""From usvdash.presets (not usvdash.config, which loads pydantic); tests/unit/test_cli_vocabulary.py
checks the names against the settings' and the simulator's."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", help="bind address (default: api.host = 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port (default: api.port = 8000)")
    parser.add_argument("--scenario", help=SCENARIO_HELP)
    parser.add_argument("--sea", choices=sea_presets(), metavar="PRESET",
                        help=f"sea preset (as for sim and trial): {', '.join(sea_presets())}")
    parser.add_argument("--tracker", help="initial tracker (default: pipeline.tracker = nanotrack)")
    parser.add_argument("--controller", help="initial controller (default: control.controller = lqr)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--video", metavar="FILE",
                        help="frames from a video file played as a live camera, instead of the simulator's"
                             " (pipeline.source = camera; the boat stays simulated unless the settings"
                             " name a real nav source and actuator)")
    source.add_argument("--camera", metavar="DEVICE",
                        help="frames from a camera: a device index (0) or an rtsp:// / http:// URL")
    parser.add_argument("--sim-speed", type=float, default=1.0,
                        help="simulated seconds per wall-clock second (tests use > 1)")
    parser.add_argument("--no-viser", action="store_true", help="do not start the 3D scene")
    parser.add_argument("--no-record", action="store_true",
                        help="do not record this run (default: MCAP files in recording.folder)")
    parser.add_argument("--record-dir", help="folder for the recordings (default: recording.folder)")
    parser.add_argument("--foxglove", nargs="?", type=int, const=-1, default=None, metavar="PORT",
                        help="also serve the recorded topics live to Foxglove on ws://127.0.0.1:PORT"
                             " (default port: recording.foxglove_port = 8765; no authentication: use an SSH tunnel)")
    parser.add_argument("--gcs", metavar="CONNECTION",
                        help="be a MAVLink camera for a ground station (QGroundControl's video"
                             " tracking), e.g. udpout:127.0.0.1:14550 (api.gcs_connection)")
    parser.add_argument("--video-rtp", metavar="HOST:PORT|off",
                        help="H.264 over RTP/UDP for a ground station (api.video.rtp; default with --gcs:"
                             " 127.0.0.1:5600, QGroundControl's UDP video port); needs usvdash[video]")
    parser.add_argument("--ssl-certfile", help="TLS certificate (needed to bind beyond loopback safely)")
    parser.add_argument("--ssl-keyfile", help="TLS private key")


def _apply_cli(settings: Settings, args: argparse.Namespace) -> Settings:
    from usvdash.config import with_override
    from usvdash.presets import with_sea_preset

    if getattr(args, "video", None) is not None:
        settings = with_override(settings, "pipeline.source", "camera")
        settings = with_override(settings, "pipeline.source_params", {"device": args.video})
    elif getattr(args, "camera", None) is not None:
        settings = with_override(settings, "pipeline.source", "camera")
        settings = with_override(settings, "pipeline.source_params", {"device": args.camera})
    if args.sea is not None:
        settings = with_sea_preset(settings, args.sea)
    for dotted, value in (
        ("api.host", args.host), ("api.port", args.port), ("sim.target.scenario", args.scenario),
        ("pipeline.tracker", args.tracker), ("control.controller", args.controller),
        ("api.gcs_connection", getattr(args, "gcs", None)), ("api.video.rtp", getattr(args, "video_rtp", None)),
    ):
        if value is not None:
            settings = with_override(settings, dotted, value)
    if args.no_viser:
        settings = with_override(settings, "api.enable_viser", False)
    if getattr(args, "no_record", False):
        settings = with_override(settings, "recording.enabled", False)
    if getattr(args, "record_dir", None):
        settings = with_override(settings, "recording.folder", args.record_dir)
    if getattr(args, "foxglove", None) is not None:
        settings = with_override(settings, "recording.foxglove", True)
        if args.foxglove >= 0:
            settings = with_override(settings, "recording.foxglove_port", args.foxglove)
    return settings


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def bind(host: str, port: int) -> socket.socket:
    """The listening socket, bound before any token is printed; ConfigError naming the field if not."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise ConfigError(f"api.port: cannot listen on {host}:{port} ({exc.strerror or exc}); "
                          "stop the other server or pick another with --port") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def _authenticator(settings: Settings) -> Authenticator:
    from usvdash.api.auth import Authenticator

    api = settings.api
    if api.operator_tokens or api.viewer_tokens:
        print("usvdash: tokens from settings (api.operator_tokens / api.viewer_tokens)")
        return Authenticator(api.operator_tokens, api.viewer_tokens)
    auth, operator, viewer = Authenticator.generated()
    print("usvdash: no tokens configured; generated for this run only:")
    print(f"  operator token: {operator}")
    print(f"  viewer token:   {viewer}")
    return auth


def check_names(args: argparse.Namespace) -> None:
    """Tracker and controller names from the command line, against the registries' names only
    (no tracker family, model or app is loaded), before the settings and anything heavy."""
    from usvdash.plugin_settings import registry_at

    for option, address in (("tracker", "usvdash.pipeline.trackers.registry:TRACKERS"),
                            ("controller", "usvdash.control.registry:CONTROLLERS")):
        name = getattr(args, option, None)
        if name is not None:
            try:
                registry_at(address).spec(name)
            except ConfigError as exc:
                raise ConfigError(f"--{option}: {exc}") from None


def check_source(settings: Settings) -> None:
    """A frame source's file or folder must exist: said in one line before any token is printed."""
    p = settings.pipeline
    params = p.source_params
    option = {"camera": "--video/--camera", "video": "pipeline.source_params.path",
              "images": "pipeline.source_params.path"}.get(p.source)
    if p.source in ("video", "images") and "path" in params:
        path, want_dir = Path(str(params["path"])), p.source == "images"
        if not (path.is_dir() if want_dir else path.is_file()):
            kind = "folder of images" if want_dir else "video file"
            raise ConfigError(f"pipeline.source_params.path: {kind} '{path}' not found ({option})")
    if p.source == "camera":
        device = str(params.get("device", 0)).strip()
        is_device = device.isdigit() or "://" in device or device.startswith("/dev/video")
        if not is_device and not Path(device).is_file():
            raise ConfigError(f"pipeline.source_params.device: '{device}' is not a camera index, a URL or an"
                              f" existing video file ({option})")


def check_video(settings: Settings) -> None:
    """The H.264 stream needs PyAV (an extra): said in one line before any token is printed.

    Asked for by address, its absence is an error; with "auto" (on because of ``--gcs``) a warning,
    and the camera then advertises no stream.
    """
    video = settings.api.video
    if video.rtp_target(settings.api.gcs_connection) is None or importlib.util.find_spec("av") is not None:
        return
    hint = "the H.264 stream needs PyAV: pip install 'usvdash[video]'"
    if video.rtp.strip() != "auto":
        raise ConfigError(f"api.video.rtp: {hint} (or --video-rtp off)")
    print(f"usvdash: WARNING: no video for the ground station: {hint}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    if not args.sim_speed > 0:
        raise ConfigError(f"--sim-speed must be > 0, got {args.sim_speed}")
    check_names(args)
    from usvdash.config import load_settings, with_override

    settings = _apply_cli(load_settings(args.config), args)
    check_source(settings)
    check_video(settings)
    from usvdash.control import available_controllers
    from usvdash.pipeline.trackers import available

    ready = available()
    reason = ready.get(settings.pipeline.tracker, "unknown tracker")
    if reason is not None and args.tracker is None and ready.get(FALLBACK_TRACKER, "") is None:
        print(f"usvdash: WARNING: tracker '{settings.pipeline.tracker}' is not ready ({reason}); "
              f"starting with '{FALLBACK_TRACKER}' instead", file=sys.stderr)
        settings = with_override(settings, "pipeline.tracker", FALLBACK_TRACKER)
    elif reason is not None:
        raise ConfigError(f"tracker '{settings.pipeline.tracker}' is not ready: {reason}")
    if settings.control.controller not in available_controllers():
        raise ConfigError(f"controller '{settings.control.controller}' unknown; choose one of: "
                          f"{', '.join(available_controllers())}")
    api = settings.api
    tls = bool(args.ssl_certfile and args.ssl_keyfile)
    if not _is_loopback(api.host) and not tls:
        print("!" * 78 + f"\nWARNING: binding {api.host} without TLS: tokens and video cross the network "
              "in clear text.\nUse --ssl-certfile/--ssl-keyfile or a TLS proxy in front.\n" + "!" * 78,
              file=sys.stderr)
    sock = bind(api.host, api.port)
    with sock:
        return _serve(settings, sock, args, tls=tls)


def _serve(settings: Settings, sock: socket.socket, args: argparse.Namespace, *, tls: bool) -> int:
    from usvdash.api.app import create_app
    from usvdash.api.server import BoundedServer, bounded_config
    from usvdash.api.server_options import uvicorn_options
    from usvdash.fast_exit import exit_now

    api = settings.api
    port = sock.getsockname()[1]
    auth = _authenticator(settings)
    rec = settings.recording
    print(f"usvdash: recording to {rec.folder}/ (MCAP; --no-record to switch off)" if rec.enabled
          else "usvdash: not recording (--no-record)")
    if rec.foxglove:
        print(f"usvdash: Foxglove live view at ws://127.0.0.1:{rec.foxglove_port} (no authentication; from"
              f" another machine: ssh -L {rec.foxglove_port}:127.0.0.1:{rec.foxglove_port} HOST)")
    scheme = "https" if tls else "http"
    print(f"usvdash: dashboard at {scheme}://{api.host}:{port}/ (log in with a token above); "
          f"API schema at /openapi.json; Ctrl-C stops it", flush=True)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("websockets").setLevel(logging.WARNING)
    app = create_app(settings, auth, sim_speed=args.sim_speed, loop_process=True)  # the loop in its own process
    config = bounded_config(app, host=api.host, port=port, log_level="warning", **uvicorn_options(settings),
                            ssl_certfile=args.ssl_certfile, ssl_keyfile=args.ssl_keyfile)
    BoundedServer(config, app).run(sockets=[sock])
    print("usvdash: stopped", flush=True)
    exit_now(0)
