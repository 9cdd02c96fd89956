"""FastAPI dependencies: the live loop, the caller, and role checks (as ``Annotated`` aliases)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Request

from usvdash.api.auth import Authenticator, Principal, Throttled
from usvdash.live import LiveLoop


def get_loop(request: Request) -> LiveLoop:
    return request.app.state.loop


def get_auth(request: Request) -> Authenticator:
    return request.app.state.auth


def throttled(exc: Throttled) -> HTTPException:
    return HTTPException(429, str(exc), headers={"Retry-After": str(max(1, round(exc.retry_after_s)))})


def get_principal(request: Request) -> Principal:
    try:
        principal = request.app.state.auth.authenticate(request)
    except Throttled as exc:
        raise throttled(exc) from None
    if principal is None:
        raise HTTPException(401, "not logged in: send 'Authorization: Bearer <token>' or log in at /api/login")
    return principal


def require_operator(principal: Annotated[Principal, Depends(get_principal)]) -> Principal:
    if not principal.is_operator:
        raise HTTPException(403, "this needs the operator role; you are logged in as viewer")
    return principal


LoopDep = Annotated[LiveLoop, Depends(get_loop)]
AuthDep = Annotated[Authenticator, Depends(get_auth)]
Viewer = Annotated[Principal, Depends(get_principal)]
Operator = Annotated[Principal, Depends(require_operator)]
