"""REST routes under /api (docs/api.md). Each handler is a thin call into the live loop."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response

from usvdash.api.auth import DEVICE_COOKIE, DEVICE_LIFETIME_S, SESSION_COOKIE, Authenticator, Throttled
from usvdash.api.connections import end_client
from usvdash.api.deps import AuthDep, LoopDep, Operator, Viewer, throttled
from usvdash.api.schemas import (
    ERROR_RESPONSES,
    EnvironmentRequest,
    KeepInRequest,
    LeaseRequest,
    LoginRequest,
    LoginResponse,
    ResetRequest,
    SelectionRequest,
    SimResetRequest,
    TargetPointRequest,
    TargetRequest,
)
from usvdash.api.sessions import NameTaken
from usvdash.config import KeepInSettings
from usvdash.control import available_controllers
from usvdash.control.supervisor import SupervisorError
from usvdash.control.supervisor.keep_in import parse_polygon
from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import available as trackers_available
from usvdash.pipeline.trackers.registry import describe as describe_trackers
from usvdash.types import Box

router = APIRouter(prefix="/api", responses=ERROR_RESPONSES)


def _status(loop: LoopDep, who: Viewer, auth: Authenticator | None = None) -> dict[str, Any]:
    status = loop.status()
    status["role"] = who.role
    status["you_hold_lease"] = status["lease_holder"] == who.client_id
    if auth is not None:
        status["lease_holder_name"] = auth.display_name(status["lease_holder"])
    return status


def _conflict(exc: SupervisorError) -> HTTPException:
    """403 for a command that needs the control lease someone else holds, 409 for other states."""
    return HTTPException(403 if exc.reason == "no_lease" else 409, str(exc))


@router.get("/health")
def health(request: Request) -> dict[str, Any]:
    """Liveness without a token: the server answers and its live loop runs."""
    loop = getattr(request.app.state, "loop", None)
    watch = getattr(loop, "watch", None)  # a loop process: false once it has exited
    return {"ok": loop is not None and not (watch is not None and watch().dead), "version": request.app.version}


@router.post("/login", response_model=LoginResponse, response_model_exclude_none=True)
def login(body: LoginRequest, auth: AuthDep, request: Request, response: Response) -> LoginResponse:
    try:
        result = auth.login(request, body.token, body.name)
    except Throttled as exc:
        raise throttled(exc) from None
    except NameTaken as exc:
        raise HTTPException(422, str(exc)) from None
    if result is None:
        raise HTTPException(401, "token: unknown token")
    session_id, principal, device = result
    secure = request.url.scheme == "https"
    response.set_cookie(SESSION_COOKIE, session_id, httponly=True, samesite="strict", secure=secure)
    if device is not None:  # none once this address's budget of new device ids is spent
        response.set_cookie(DEVICE_COOKIE, device, httponly=True, samesite="strict", secure=secure,
                            max_age=int(DEVICE_LIFETIME_S))
    return LoginResponse(role=principal.role, name=principal.name)


@router.post("/logout")
async def logout(auth: AuthDep, request: Request, response: Response) -> dict[str, bool]:
    """End this session: its sockets close (4401) and its control lease, if held, is released."""
    session_id = request.cookies.get(SESSION_COOKIE)
    principal = auth.logout(session_id) if session_id else None
    if principal is not None:
        await end_client(request.app, principal.client_id, "logged out")
    response.delete_cookie(SESSION_COOKIE)
    return {"ok": True}


@router.get("/status")
def status(loop: LoopDep, who: Viewer, auth: AuthDep) -> dict[str, Any]:
    return _status(loop, who, auth)


@router.get("/trackers")
def trackers(who: Viewer) -> list[dict[str, Any]]:
    ready = trackers_available()
    return [
        {
            "name": d["name"],
            "description": d["description"],
            "ready": ready.get(d["name"]) is None,
            "reason": ready.get(d["name"]),
        }
        for d in describe_trackers()
        if d["name"] != "oracle"  # see _operator_trackers
    ]


def _operator_trackers() -> list[str]:
    """The trackers an operator may pick: all but ``oracle`` (it needs the simulator's truth:
    for trials, not for operators)."""
    return [d["name"] for d in describe_trackers() if d["name"] != "oracle"]


@router.get("/controllers")
def controllers(who: Viewer) -> list[dict[str, str]]:
    return [{"name": n, "description": d} for n, d in available_controllers().items()]


@router.put("/selection")
def selection(body: SelectionRequest, loop: LoopDep, who: Operator) -> dict[str, Any]:
    """Switch; the answer shows the state the loop will be in. A switch takes effect between two
    frames (tracker) or control periods (controller): until then its field is listed in ``pending``."""
    if body.tracker is not None:
        offered = _operator_trackers()
        if body.tracker not in offered:  # e.g. "oracle": for trials; its error would show internals
            raise HTTPException(422, f"tracker: '{body.tracker[:64]}' is not offered here; choose one of: "
                                     f"{', '.join(offered)}")
    switches = (("tracker", body.tracker, loop.switch_tracker),
                ("controller", body.controller, loop.switch_controller))
    for field, name, switch in switches:
        if name is None:
            continue
        try:
            switch(who.client_id, name)
        except SupervisorError as exc:
            raise _conflict(exc) from None
        except ConfigError as exc:
            raise HTTPException(422, f"{field}: {exc}") from None
    status = _status(loop, who)
    running = {"tracker": status["tracker"], "controller": status["controller"]}
    pending = []
    for field, name, _ in switches:
        if name is not None:
            status[field] = name
            if running[field] != name:
                pending.append(field)
    status["running"] = running
    status["pending"] = pending
    return status


@router.post("/target")
def set_target(body: TargetRequest, loop: LoopDep, who: Operator) -> dict[str, Any]:
    size = loop.frame_size()
    if size is None:
        raise HTTPException(409, "no camera frame yet: wait for the video before picking a target")
    box = Box.from_normalized(body.x0, body.y0, body.x1, body.y1, *size)
    try:
        loop.select_target(who.client_id, box)
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return {"box": list(box.as_tuple())}


@router.post("/target/point")
def set_target_point(body: TargetPointRequest, loop: LoopDep, who: Operator) -> dict[str, Any]:
    """Track what lies at a clicked pixel: the box is proposed around it on the newest frame."""
    size = loop.frame_size()
    if size is None:
        raise HTTPException(409, "no camera frame yet: wait for the video before picking a target")
    width, height = size
    try:
        box = loop.select_point(who.client_id, body.x * width, body.y * height, body.radius * width)
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return {"box": list(box.as_tuple())}


@router.delete("/target")
def clear_target(loop: LoopDep, who: Operator) -> dict[str, Any]:
    try:
        loop.clear_target(who.client_id)
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return _status(loop, who)


@router.post("/lease")
def take_lease(loop: LoopDep, who: Operator, auth: AuthDep,
               body: LeaseRequest | None = None) -> dict[str, Any]:
    try:
        loop.acquire_lease(who.client_id, take_over=bool(body and body.take_over))
    except SupervisorError as exc:
        holder = loop.status()["lease_holder"]
        conflict = _conflict(exc)
        if holder:  # name the holder as people know them, not by their session id
            conflict.detail = str(conflict.detail).replace(f"'{holder}'", f"'{auth.display_name(holder)}'")
        raise conflict from None
    return _status(loop, who, auth)


@router.delete("/lease")
def release_lease(loop: LoopDep, who: Operator, auth: AuthDep) -> dict[str, Any]:
    loop.release_lease(who.client_id)
    return _status(loop, who, auth)


@router.post("/arm")
def arm(loop: LoopDep, who: Operator) -> dict[str, Any]:
    try:
        loop.arm(who.client_id)
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return _status(loop, who)


@router.post("/disarm")
def disarm(loop: LoopDep, who: Operator) -> dict[str, Any]:
    """Disarm; an armed boat only by the lease holder while one holds it (403; the e-stop is open to all)."""
    try:
        loop.disarm(who.client_id)
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return _status(loop, who)


@router.post("/estop")
def estop(loop: LoopDep, who: Operator) -> dict[str, Any]:
    loop.estop(who.client_id)
    return _status(loop, who)


@router.put("/keep_in")
def set_keep_in(body: KeepInRequest, loop: LoopDep, who: Operator) -> dict[str, Any]:
    """Set or clear the keep-in area; only the lease holder (403 otherwise), a bad polygon is a 422
    naming the position at fault."""
    if body.area is not None:
        try:
            parse_polygon(body.area, "area")
        except ValueError as exc:
            raise HTTPException(422, str(exc)) from None
    try:
        loop.set_keep_in(who.client_id, KeepInSettings.model_validate(body.model_dump()))
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return _status(loop, who)


@router.post("/reset")
def reset(loop: LoopDep, who: Operator, body: ResetRequest | None = None) -> dict[str, Any]:
    try:
        loop.reset_estop(who.client_id, confirm=bool(body and body.confirm))
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return _status(loop, who)


@router.get("/sim/environment")
def get_environment(loop: LoopDep, who: Viewer) -> dict[str, Any]:
    return loop.environment()


@router.put("/sim/environment")
def put_environment(body: EnvironmentRequest, loop: LoopDep, who: Operator) -> dict[str, Any]:
    changes = body.model_dump(exclude_none=True)
    try:
        return loop.set_environment(who.client_id, **changes)
    except SupervisorError as exc:
        raise _conflict(exc) from None
    except ConfigError as exc:
        raise HTTPException(422, str(exc)) from None


@router.post("/sim/reset")
def reset_sim(loop: LoopDep, who: Operator, body: SimResetRequest | None = None) -> dict[str, Any]:
    try:
        loop.reset_world(who.client_id, body.seed if body else None)
    except SupervisorError as exc:
        raise _conflict(exc) from None
    return _status(loop, who)


@router.get("/sim/truth")
def truth(loop: LoopDep, who: Viewer) -> dict[str, Any]:
    return loop.truth()


@router.get("/viz")
def viz(request: Request, who: Viewer) -> dict[str, Any]:
    scene = request.app.state.scene
    return {"enabled": scene is not None, "path": "/viz/" if scene is not None else None}
