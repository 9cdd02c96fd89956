"""The operator's commands to the loop: the command half of ``usvdash.operator.OperatorInterface``.

The API calls nothing else. Commands that steer or change the world need the control lease when
someone holds it (``SupervisorError`` ``no_lease``); every command is recorded with its client.
They come from the API's thread and touch the stages only through their own thread-safe entry
points (a pick is queued for the next frame, a controller switch for the next period).
"""

from __future__ import annotations

from typing import Any

from usvdash.config import KeepInSettings
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.loop.core import LoopCore
from usvdash.pipeline.proposal import propose_box
from usvdash.pipeline.trackers import available as trackers_available
from usvdash.types import Box
from usvdash.world import SimulatedWorld, simulator_of


class LoopCommands:
    """The operator's commands and views on one ``LoopCore``."""

    def __init__(self, core: LoopCore) -> None:
        self.core = core

    # ------------------------------------------------------------------ the target
    def select_target(self, client_id: str, box: Box) -> None:
        self._steer(client_id, "pick the target")
        self.core.pending_pick = box
        self.core.stages.perception.select_target(box)
        self._record(client_id, "select_target", {"box": list(box.as_tuple())})

    def select_point(self, client_id: str, x_px: float, y_px: float, radius_px: float) -> Box:
        """Track what lies at a clicked pixel: a box proposed around it on the newest frame."""
        self._steer(client_id, "pick the target")
        image = self.core.latest_image
        if image is None:
            raise ConfigError("no frame yet to pick a point on")
        box = propose_box(image, x_px, y_px, radius_px)
        self.core.stages.perception.select_target(box)
        return box

    def clear_target(self, client_id: str) -> None:
        self._steer(client_id, "clear the target")
        self.core.stages.perception.clear_target()
        self.core.stages.supervisor.disarm("disarmed: target cleared")
        self._record(client_id, "clear_target")

    def tracked_box(self) -> Box | None:
        """The tracker's box on the newest frame (None: no target, or no box this frame)."""
        latest = self.core.latest
        if latest is None or not self.core.stages.perception.target_selected or latest.track is None:
            return None
        return latest.track.box

    def frame_size(self) -> tuple[int, int] | None:
        """The size of the newest frame (picked boxes are in its pixels); None before one."""
        latest = self.core.latest
        return None if latest is None else latest.frame_size

    # ------------------------------------------------------------------ the plug-ins
    def switch_tracker(self, client_id: str, name: str) -> None:
        self._steer(client_id, "switch the tracker")
        ready = trackers_available()
        if name not in ready:
            raise UnknownNameError("tracker", name, ready)
        if ready[name] is not None:
            raise ConfigError(f"tracker '{name}' is not ready: {ready[name]}")
        self.core.stages.perception.tracker.switch(name)
        self._record(client_id, "switch_tracker", {"tracker": name})

    def switch_controller(self, client_id: str, name: str) -> None:
        self._steer(client_id, "switch the controller")
        self.core.stages.control.switch_controller(name)
        self._record(client_id, "switch_controller", {"controller": name})

    # ------------------------------------------------------------------ arming, the e-stop, the lease
    def arm(self, client_id: str) -> None:
        latest = self.core.latest
        self.core.stages.supervisor.arm(client_id, target_selected=self.core.stages.perception.target_selected,
                                        verdict=latest.verdict if latest is not None else "none")
        self._record(client_id, "arm")

    def disarm(self, client_id: str) -> None:
        """An armed boat: only the lease holder while one holds it (the e-stop is open to all)."""
        self.core.stages.supervisor.disarm(f"disarmed by '{client_id}'", client_id=client_id)
        self._record(client_id, "disarm")

    def estop(self, client_id: str | None) -> None:
        """Open to every operator; zeroes the thrusters now, not at the next period."""
        self.core.stages.control.estop(client_id)
        self._record(client_id, "estop")

    def reset_estop(self, client_id: str, confirm: bool) -> None:
        self.core.stages.supervisor.reset_estop(confirm, client_id)
        self._record(client_id, "reset_estop")

    def acquire_lease(self, client_id: str, take_over: bool = False) -> None:
        self.core.stages.supervisor.acquire_lease(client_id, take_over)

    def release_lease(self, client_id: str) -> None:
        self.core.stages.supervisor.release_lease(client_id)

    def set_keep_in(self, client_id: str, keep_in: KeepInSettings) -> None:
        """Replace the keep-in area (only the lease holder; SupervisorError ``no_lease``)."""
        self.core.stages.supervisor.set_keep_in(client_id, keep_in)
        self._record(client_id, "set_keep_in", keep_in.model_dump())

    # ------------------------------------------------------------------ teleop and the control link
    def heartbeat(self, client_id: str, sent_s: float | None = None) -> None:
        """``sent_s``: when the client sent it, on ``time.monotonic`` (None: now)."""
        self.core.stages.supervisor.heartbeat(client_id, sent_s)

    def manual(self, client_id: str, surge: float, yaw: float, sent_s: float | None = None) -> None:
        self.core.stages.supervisor.manual(client_id, surge, yaw, sent_s)
        self._record(client_id, "manual", {"surge": surge, "yaw": yaw})

    def control_link_opened(self, client_id: str) -> None:
        self.core.stages.supervisor.link_opened(client_id)

    def control_link_closed(self, client_id: str) -> None:
        self.core.stages.supervisor.link_closed(client_id)

    # ------------------------------------------------------------------ the simulator's controls
    def environment(self) -> dict[str, Any]:
        return dict(self._sim().environment())

    def set_environment(self, client_id: str, **changes: Any) -> dict[str, Any]:
        self._steer(client_id, "change the sea")
        result = dict(self._sim().set_environment(**changes))
        self._record(client_id, "set_environment", result)
        return result

    def reset_world(self, client_id: str, seed: int | None = None) -> None:
        """Start the scenario again (optionally with another seed): disarmed, no target."""
        sim = self._sim()
        self._steer(client_id, "restart the world")
        self.core.stages.perception.clear_target()
        self.core.stages.supervisor.disarm("disarmed: scenario restarted")
        sim.reset(seed)
        self.core.restart()
        self._record(client_id, "reset_world", {"seed": seed})

    def truth(self) -> dict[str, Any]:
        return dict(self._sim().truth())

    # ------------------------------------------------------------------ internals
    def _sim(self) -> SimulatedWorld:
        sim = simulator_of(self.core.stages.backend)
        if sim is None:
            raise ConfigError("this world has no simulator (real devices)")
        return sim

    def _steer(self, client_id: str, action: str) -> None:
        """Commands that steer or change the world: refused while another client holds the lease."""
        supervisor = self.core.stages.supervisor
        holder = supervisor.lease_holder
        if holder is not None and holder != client_id:
            supervisor.require_lease(client_id, action)

    def _record(self, client_id: str | None, command: str, data: dict[str, Any] | None = None) -> None:
        recorder = self.core.recorder
        if recorder is not None:
            recorder.command(self.core.stages.backend.now_s(), client_id, command, data)
