"""What crosses between the API process and the loop process: small frozen dataclasses, pickled.

In (API -> loop): ``Request`` (an operator command or query, with the caller's client id as its
first argument and an expiry on the shared monotonic clock) and ``Stop``. Out (loop -> API):
``Reply`` (one per request), ``Ready`` / ``Failed`` (start-up), and the stream: ``TelemetryOut``,
``StatusOut``, ``FrameOut`` (a notice that a frame lies in the shared-memory ring). Errors cross as
their kind and text and are raised again on the API side (``raise_error``), so the routes map them
as they map the in-process loop's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from usvdash.control.supervisor import SupervisorError
from usvdash.errors import ConfigError

ErrorKind = Literal["supervisor", "config", "value", "internal"]


@dataclass(frozen=True)
class Request:
    """One operator command or query. ``expires_s`` is ``time.monotonic()`` seconds (one clock for
    every process of the machine): a request the loop reads after it is refused, never applied."""

    id: int
    name: str
    args: tuple[Any, ...]
    kwargs: dict[str, Any]
    expires_s: float
    reply: bool = True


@dataclass(frozen=True)
class Stop:
    """Zero the thrust, stop the loop, finish the recording and exit, within ``timeout_s``."""

    timeout_s: float


@dataclass(frozen=True)
class Reply:
    id: int
    value: Any = None
    error_kind: ErrorKind | None = None
    error: str = ""
    reason: str = ""
    status: dict[str, Any] | None = None
    """The loop's status right after the command (so an answer shows its effect)."""


@dataclass(frozen=True)
class Ready:
    status: dict[str, Any]
    shm_prefix: str


@dataclass(frozen=True)
class Failed:
    error_kind: ErrorKind
    error: str


@dataclass(frozen=True)
class TelemetryOut:
    telemetry: dict[str, Any]


@dataclass(frozen=True)
class StatusOut:
    status: dict[str, Any]


@dataclass(frozen=True)
class FrameOut:
    """A frame in the ring: segment ``name``, slot ``slot``, written as ``seq``."""

    name: str
    slot: int
    seq: int


def error_of(exc: BaseException) -> tuple[ErrorKind, str, str]:
    """(kind, text, supervisor reason) of an exception raised by a loop command."""
    if isinstance(exc, SupervisorError):
        return "supervisor", str(exc), exc.reason
    if isinstance(exc, ConfigError):
        return "config", str(exc), ""
    if isinstance(exc, ValueError):
        return "value", str(exc), ""
    return "internal", f"{type(exc).__name__}: {exc}", ""


def raise_error(kind: ErrorKind, text: str, reason: str = "") -> None:
    """Raise what the loop raised, as the in-process loop would have."""
    if kind == "supervisor":
        raise SupervisorError(text, reason or "conflict")
    if kind == "config":
        raise ConfigError(text)
    if kind == "value":
        raise ValueError(text)
    raise RuntimeError(f"the control loop failed on this command: {text}")
