"""``usvdash replay FILE``: a recording in the dashboard, as it was, with a timeline on the page."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from usvdash.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="an MCAP recording (from usvdash serve; one cut short by a kill works too)")
    parser.add_argument("--host", help="bind address (default: api.host = 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port (default: api.port = 8000)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed, 0.05-20 (default 1)")
    parser.add_argument("--paused", action="store_true", help="start paused at the beginning")
    parser.add_argument("--tracker", help="re-run this tracker on the recording through the live loop"
                        " (pick the target on the page; open loop: the boat moves as recorded)")
    parser.add_argument("--controller", help="with --tracker: the controller (default: the recording's)")


def run(args: argparse.Namespace) -> int:
    from usvdash.api.cli import check_names

    check_names(args)  # a misspelt --tracker/--controller fails before the recording is read
    if not Path(args.file).is_file():  # and a wrong path before the app and the reader load
        raise ConfigError(f"recording '{args.file}' not found")
    from usvdash.api.app import create_app
    from usvdash.api.cli import _authenticator
    from usvdash.api.server import BoundedServer, bounded_config
    from usvdash.config import load_settings, with_override
    from usvdash.fast_exit import exit_now
    from usvdash.recording.player import ReplayPlayer
    from usvdash.recording.reader import open_recording

    path = Path(args.file)
    recording = open_recording(path)  # a bad file fails here, before the server starts
    if not recording.frames:
        raise ConfigError(f"recording '{path}' has no camera frames")
    settings = load_settings(args.config)
    if args.tracker or args.controller:
        from usvdash.recording.rerun import recording_settings

        settings = recording_settings(recording)  # guidance and supervisor as they were
        settings = with_override(settings, "recording.enabled", False)
        settings = with_override(settings, "api.enable_viser", False)
    for dotted, value in (("api.host", args.host), ("api.port", args.port),
                          ("pipeline.tracker", args.tracker), ("control.controller", args.controller)):
        if value is not None:
            settings = with_override(settings, dotted, value)
    player_args = {"speed": args.speed, "playing": not args.paused}
    ReplayPlayer(recording, **player_args)  # checks the speed before the server starts
    make_loop: Callable[[], Any] = lambda: ReplayPlayer(recording, **player_args)  # noqa: E731
    if args.tracker or args.controller:
        from usvdash.recording.rerun_live import ReplayLoop

        def make_loop() -> Any:
            loop = ReplayLoop(settings, recording, speed=args.speed)
            if args.paused:
                loop.replay_control(playing=False)
            return loop
    auth = _authenticator(settings)
    api = settings.api
    state = "complete" if recording.complete else "cut short (read up to its last whole chunk)"
    print(f"usvdash: replaying {path} ({recording.duration_s:.1f} s, {len(recording.frames)} frames, {state})")
    print(f"usvdash: dashboard at http://{api.host}:{api.port}/ (log in with a token above); Ctrl-C stops it",
          flush=True)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    app = create_app(settings, auth, make_loop=make_loop)
    BoundedServer(bounded_config(app, host=api.host, port=api.port, log_level="warning",
                                 ws_per_message_deflate=False), app).run()
    print("usvdash: stopped", flush=True)
    exit_now(0)
