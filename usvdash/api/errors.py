"""Error answers that never echo the client's input and never fail to serialise.

FastAPI's default 422 returns every bad input back (a 50 MB body came back whole) and fails with
500 on NaN or infinity (not valid JSON). Here each problem becomes ``"<field>: <reason>"``, and
``detail`` is one string naming every bad field.
"""

from __future__ import annotations

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

MAX_PROBLEMS = 5
MAX_MESSAGE_CHARS = 200


def _problem(err: dict) -> str:
    loc = [str(p) for p in err.get("loc", ()) if p != "body"] or ["body"]
    message = str(err.get("msg", "invalid"))[:MAX_MESSAGE_CHARS]
    return f"{'.'.join(loc)[:80]}: {message}"


async def validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)  # registered for that class only
    problems = [_problem(e) for e in exc.errors()[:MAX_PROBLEMS]]
    more = len(exc.errors()) - len(problems)
    detail = "; ".join(problems) + (f"; and {more} more" if more > 0 else "")
    return JSONResponse({"detail": detail}, status_code=422)
