"""The app factory: settings in, a FastAPI app (REST + WebSockets + the page) out.

The live loop and the 3D scene start with the app (lifespan) and stop with it; thrust is zeroed
on the way out. Middleware, outermost first: security headers, Host check, rate limits of the
routes without a credential, body-size limit, CSRF.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib.util
import logging
import os
import sys
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from usvdash import __version__
from usvdash.api import replay, routes, sockets, vizproxy, webrtc_routes
from usvdash.api.auth import Authenticator
from usvdash.api.connections import Connections, end_client
from usvdash.api.errors import validation_error
from usvdash.api.middleware.body_limit import BodyLimitMiddleware
from usvdash.api.middleware.csrf import CsrfMiddleware
from usvdash.api.middleware.host_check import HostCheckMiddleware
from usvdash.api.middleware.rate_limit import RateLimitMiddleware
from usvdash.api.middleware.security_headers import SecurityHeadersMiddleware
from usvdash.api.origins import allowed_host_names
from usvdash.api.video import VideoLadder
from usvdash.config import Settings
from usvdash.errors import ConfigError
from usvdash.live import LiveLoop
from usvdash.operator import LoopUnavailable
from usvdash.tiles import tile_origin

log = logging.getLogger(__name__)

SESSION_SWEEP_S = 1.0
LOOP_STOP_TIMEOUT_S = 1.0
"""The loop's share of the 2 s a stop may take (usvdash.api.server: sockets and uvicorn first)."""
RTC_CLOSE_TIMEOUT_S = 0.3


def web_dir() -> Path:
    """The static page: ``$USVDASH_WEB_DIR``, the source checkout's ``web/``, or the installed copy
    (``<prefix>/share/usvdash/web``, from pyproject's data-files) of a non-editable install."""
    env = os.environ.get("USVDASH_WEB_DIR")
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parents[2] / "web"
    if checkout.is_dir():
        return checkout
    return Path(sys.prefix) / "share" / "usvdash" / "web"


async def _end_sessions(app: FastAPI) -> None:
    """Once a second: expired sessions lose their sockets (4401) and their control lease."""
    while True:
        await asyncio.sleep(SESSION_SWEEP_S)
        for principal in app.state.auth.expire():
            await end_client(app, principal.client_id, "session expired")


def _start_video_rtp(settings: Settings, loop: Any) -> Any:
    """The H.264/RTP stream for a ground station (``api.video``), or None when it is off."""
    video = settings.api.video
    target = video.rtp_target(settings.api.gcs_connection)
    if target is None:
        return None
    if video.rtp.strip() == "auto" and importlib.util.find_spec("av") is None:
        log.warning("no H.264 video for the ground station: PyAV is missing (pip install 'usvdash[video]')")
        return None
    from usvdash.video.stream import RtpVideoStream

    stream = RtpVideoStream(loop.bus, *target, bitrate_bps=video.bitrate_bps, gop_frames=video.gop_frames,
                            framerate_hz=video.framerate_hz, codec=video.encoder,
                            hfov_deg=settings.sim.camera.hfov_deg)
    log.info("H.264 video over RTP to %s:%d", *target)
    return stream


def _loop_client(settings: Settings, sim_speed: float) -> Any:
    """The loop process's client, recording (and serving Foxglove) on the loop's side."""
    from usvdash.loopproc import HostOptions, LoopClient, shm_prefix

    rec, api = settings.recording, settings.api
    options = HostOptions(sim_speed=sim_speed, record=rec.enabled, foxglove=rec.foxglove,
                          raw_frames=api.video.rtp_target(api.gcs_connection) is not None,
                          shm_prefix=shm_prefix())
    return LoopClient(settings, options)


def create_app(settings: Settings, auth: Authenticator, *, sim_speed: float = 1.0,
               make_loop: Callable[[], Any] | None = None, loop_process: bool = False) -> FastAPI:
    """Build the app. The loop is created and started in the lifespan, not here.

    Args:
        make_loop: builds what the API drives instead of a ``LiveLoop`` (``usvdash replay``: a
            ``ReplayPlayer``); it is not recorded and has no 3D scene.
        loop_process: run the loop (and its recording) in a process of its own, driven through
            ``usvdash.loopproc.LoopClient`` (``usvdash serve``); else in this process's threads
            (in-thread test servers, which read the loop's state directly).
    """
    api = settings.api

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        loop: Any
        if make_loop is not None:
            loop = make_loop()
        elif loop_process:
            loop = _loop_client(settings, sim_speed)
        else:
            loop = LiveLoop(settings, sim_speed=sim_speed)
            rec = settings.recording
            if rec.enabled or rec.foxglove:
                taps: list[Any] = []
                if rec.foxglove:
                    from usvdash.recording.foxglove_live import FoxgloveLive

                    taps.append(FoxgloveLive(rec.foxglove_port))
                    app.state.foxglove = taps[-1]
                loop.start_recording("serve", files=rec.enabled, taps=taps)
        app.state.loop = loop
        app.state.scene = None
        if api.enable_viser and make_loop is None:
            from usvdash.viz.scene import Scene3D

            cam = settings.sim.camera
            app.state.scene = Scene3D(loop.bus, port=api.viser_port, hfov_deg=cam.hfov_deg,
                                      aspect=cam.width_px / cam.height_px)
        loop.start()
        app.state.video_rtp = _start_video_rtp(settings, loop) if make_loop is None else None
        gcs = None
        if settings.api.gcs_connection:
            from usvdash.gcs.camera import GcsCamera

            gcs = GcsCamera(loop, settings.api.gcs_connection, system_id=settings.api.gcs_system_id,
                            status_hz=settings.api.gcs_status_hz, video=app.state.video_rtp)
        app.state.gcs = gcs
        sweeper = asyncio.create_task(_end_sessions(app))
        try:
            yield
        finally:
            if gcs is not None:
                gcs.close()
            if app.state.video_rtp is not None:
                app.state.video_rtp.close()
            sweeper.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sweeper
            if app.state.rtc_peers is not None:  # WebRTC viewers: DTLS closed, encoders dropped
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(app.state.rtc_peers.close_all(), RTC_CLOSE_TIMEOUT_S)
            if isinstance(loop, LiveLoop) or loop_process:
                loop.stop(timeout_s=LOOP_STOP_TIMEOUT_S)  # zero thrust, finish the recording
            else:
                loop.stop()
            if app.state.scene is not None:
                app.state.scene.close()

    # No /docs or /redoc: FastAPI's pages load their scripts from a CDN, which the CSP forbids
    # and which would run on the dashboard's origin. The schema stays at /openapi.json.
    app = FastAPI(title="usvdash", version=__version__, lifespan=lifespan, docs_url=None,
                  redoc_url=None, description="Operator API of usvdash (docs/api.md).")
    auth.configure(session_idle_s=api.session_idle_s, session_max_s=api.session_max_s,
                   max_sessions=api.max_sessions, max_failures=api.auth_max_failures,
                   window_s=api.auth_window_s, new_devices_per_address=api.limits.new_devices_per_address,
                   new_devices_window_s=api.limits.new_devices_window_s)
    app.state.settings = settings
    app.state.auth = auth
    app.state.connections = Connections()
    app.state.ladder = VideoLadder()
    app.state.viewers = {}
    app.state.rtc_peers = None  # usvdash.api.video.rtc_peers.RtcPeers, made on the first offer
    if api.webrtc.enabled and api.webrtc.host_addresses and importlib.util.find_spec("aiortc") is not None:
        from usvdash.api.video.rtc_ice import use_host_addresses

        use_host_addresses(api.webrtc.host_addresses)  # at start: every ICE agent of this process uses them
    app.include_router(routes.router)
    app.include_router(sockets.router)
    app.include_router(webrtc_routes.router)
    app.include_router(vizproxy.router)
    # add_middleware wraps: the last added runs first. Security headers outermost: the 400, 403,
    # 413 and 429 answers of the checks inside carry them too.
    app.add_middleware(CsrfMiddleware, extra_origins=api.allowed_origins)
    app.add_middleware(BodyLimitMiddleware, max_bytes=api.max_body_bytes)
    app.add_middleware(RateLimitMiddleware)
    app.add_middleware(HostCheckMiddleware, allowed=allowed_host_names(api.host, api.allowed_hosts))
    app.add_middleware(SecurityHeadersMiddleware,
                       tile_origin=tile_origin(api.chart_tiles) if api.chart_tiles else None)
    app.add_exception_handler(RequestValidationError, validation_error)
    app.include_router(replay.router)

    @app.exception_handler(LoopUnavailable)
    async def _loop_unavailable(request: Request, exc: LoopUnavailable) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503)

    @app.exception_handler(ConfigError)
    async def _config_error(request: Request, exc: ConfigError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    static = web_dir()
    if static.is_dir():
        app.mount("/static", StaticFiles(directory=static), name="static")

        @app.get("/", include_in_schema=False)
        def index() -> FileResponse:
            return FileResponse(static / "index.html", headers={"Cache-Control": "no-cache"})
    else:
        log.warning("web folder %s not found: serving the API only", static)
    return app
