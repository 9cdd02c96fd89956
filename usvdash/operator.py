"""The operator interface: what the API, the GCS camera and the replay players may ask of a loop.

One typed shape (issue 28) for everything that stands behind ``app.state.loop``: the in-process
``usvdash.live.LiveLoop``, the client of the loop process (``usvdash.loopproc.LoopClient``, what
``usvdash serve`` runs) and the replay players (``usvdash.recording.player.ReplayPlayer``,
``usvdash.recording.rerun_live.ReplayLoop``). Commands take the caller's ``client_id``: the loop
checks the control lease itself (``SupervisorError`` ``no_lease``), whoever asks. A loop that cannot
answer (its process died or is stuck) raises ``LoopUnavailable``; the API turns it into a 503.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from usvdash.config import KeepInSettings
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.types import Box


class LoopUnavailable(RuntimeError):
    """The control loop cannot take the request now (its process exited, or did not answer in time)."""


@runtime_checkable
class OperatorInterface(Protocol):
    """The operator's commands and views of one loop (lease rules: docs/safety.md).

    Telemetry is a subscription to ``bus``: topics ``telemetry`` (dict per control period),
    ``video`` (packed JPEG + metadata), ``frame_meta`` and ``camera_frame`` (the raw frame for the
    H.264 encoder); ``status()`` is ``usvdash.payloads.Status`` as JSON-ready values.
    """

    bus: TelemetryBus

    def start(self) -> None: ...

    def stop(self, timeout_s: float | None = None) -> None: ...

    def status(self) -> dict[str, Any]: ...

    def frame_size(self) -> tuple[int, int] | None: ...

    def tracked_box(self) -> Box | None: ...

    # picking and clearing the target
    def select_target(self, client_id: str, box: Box) -> None: ...

    def select_point(self, client_id: str, x_px: float, y_px: float, radius_px: float) -> Box: ...

    def clear_target(self, client_id: str) -> None: ...

    def switch_tracker(self, client_id: str, name: str) -> None: ...

    def switch_controller(self, client_id: str, name: str) -> None: ...

    # arming, the e-stop and the lease
    def arm(self, client_id: str) -> None: ...

    def disarm(self, client_id: str) -> None: ...

    def estop(self, client_id: str | None) -> None: ...

    def reset_estop(self, client_id: str, confirm: bool) -> None: ...

    def acquire_lease(self, client_id: str, take_over: bool = False) -> None: ...

    def release_lease(self, client_id: str) -> None: ...

    def set_keep_in(self, client_id: str, keep_in: KeepInSettings) -> None: ...

    # teleop and the control link (``sent_s``: when the client sent it, ``time.monotonic`` seconds)
    def heartbeat(self, client_id: str, sent_s: float | None = None) -> None: ...

    def manual(self, client_id: str, surge: float, yaw: float, sent_s: float | None = None) -> None: ...

    def control_link_opened(self, client_id: str) -> None: ...

    def control_link_closed(self, client_id: str) -> None: ...

    # the simulator's controls (ConfigError on real devices)
    def environment(self) -> dict[str, Any]: ...

    def set_environment(self, client_id: str, **changes: Any) -> dict[str, Any]: ...

    def reset_world(self, client_id: str, seed: int | None = None) -> None: ...

    def truth(self) -> dict[str, Any]: ...


@runtime_checkable
class ReplayControls(Protocol):
    """The replay timeline (``usvdash replay``): what ``/api/replay`` drives besides the operator interface."""

    is_replay: bool

    def replay_state(self) -> dict[str, Any]: ...

    def replay_control(self, *, playing: bool | None = None, speed: float | None = None,
                       seek_s: float | None = None) -> dict[str, Any]: ...

    def telemetry_window(self, t0_s: float, t1_s: float) -> list[dict[str, Any]]: ...


OPERATOR_COMMANDS: tuple[str, ...] = (
    "select_target", "select_point", "clear_target", "switch_tracker", "switch_controller", "arm",
    "disarm", "estop", "reset_estop", "acquire_lease", "release_lease", "set_keep_in", "heartbeat",
    "manual", "control_link_opened", "control_link_closed", "set_environment", "reset_world",
)
"""The commands that carry a ``client_id`` (first argument): what the loop process accepts from the API."""

OPERATOR_QUERIES: tuple[str, ...] = ("frame_size", "tracked_box", "environment", "truth")
"""Reads the loop process answers besides the status it streams."""

__all__ = ["OPERATOR_COMMANDS", "OPERATOR_QUERIES", "LoopUnavailable", "OperatorInterface", "ReplayControls"]
