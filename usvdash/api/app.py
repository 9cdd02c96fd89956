"""The app factory: settings in, a FastAPI app (REST + WebSockets + the page) out.

The live loop and the 3D scene start with the app (lifespan) and stop with it; thrust is zeroed
on the way out.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import AsyncIterator
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from usvdash import __version__
from usvdash.api import routes, sockets, vizproxy
from usvdash.api.auth import Authenticator, LoginThrottle
from usvdash.config import Settings
from usvdash.errors import ConfigError
from usvdash.live import LiveLoop

log = logging.getLogger(__name__)


def web_dir() -> Path:
    """The static page: ``$USVDASH_WEB_DIR`` or the repository's ``web/``."""
    return Path(os.environ.get("USVDASH_WEB_DIR") or Path(__file__).resolve().parents[2] / "web")


def create_app(settings: Settings, auth: Authenticator, *, sim_speed: float = 1.0) -> FastAPI:
    """Build the app. The loop is created and started in the lifespan, not here."""

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        loop = LiveLoop(settings, sim_speed=sim_speed)
        app.state.loop = loop
        app.state.scene = None
        if settings.api.enable_viser:
            from usvdash.viz.scene import Scene3D

            cam = settings.sim.camera  # the 3D view's frustum
            app.state.scene = Scene3D(loop.bus, port=settings.api.viser_port, hfov_deg=cam.hfov_deg,
                                      aspect=cam.width_px / cam.height_px)
        loop.start()
        gcs = None
        if settings.api.gcs_connection:
            from usvdash.gcs.camera import GcsCamera

            gcs = GcsCamera(loop, settings.api.gcs_connection, system_id=settings.api.gcs_system_id,
                            status_hz=settings.api.gcs_status_hz)
        app.state.gcs = gcs
        try:
            yield
        finally:
            if gcs is not None:
                gcs.close()
            loop.stop()
            if app.state.scene is not None:
                app.state.scene.close()

    app = FastAPI(title="usvdash", version=__version__, lifespan=lifespan,
                  description="Operator API of usvdash (docs/api.md).")
    app.state.settings = settings
    app.state.auth = auth
    app.state.login_throttle = LoginThrottle()
    app.include_router(routes.router)
    app.include_router(sockets.router)
    app.include_router(vizproxy.router)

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
