"""A recording played back as it was: the dashboard's video, overlays, plots and status.

``ReplayPlayer`` stands where ``LiveLoop`` stands for the API: it publishes on a ``TelemetryBus``
the recorded frames (with the recorded boxes as the video's metadata), the recorded telemetry and
serves the recorded status, on a ``ReplayClock`` the page plays, pauses, speeds up and seeks.
Every time it publishes is on the recording's timeline (seconds from its start). Commands that
would steer are refused: a replay of what was is read-only (``usvdash replay --tracker`` re-runs a
tracker instead, through the live loop, open loop).
"""

from __future__ import annotations

import bisect
import threading
import time
from pathlib import Path
from typing import Any, NoReturn

from usvdash.config import KeepInSettings
from usvdash.errors import ConfigError
from usvdash.payloads import VideoMeta
from usvdash.pipeline.encode import pack_video_message
from usvdash.pipeline.telemetry import TelemetryBus
from usvdash.recording import records as R
from usvdash.recording.reader import RecordedFrame, Recording, open_recording
from usvdash.recording.replay import ReplayClock
from usvdash.types import Box

TICK_S = 0.005


class ReadOnlyReplay(ConfigError):
    """A command sent to a replay of what was recorded."""


def _refuse(name: str) -> NoReturn:
    raise ReadOnlyReplay(f"{name}: this is a replay of a recording as it was; it takes no commands"
                         " (usvdash replay --tracker NAME re-runs a tracker on it)")


class ReplayPlayer:
    """Plays ``recording`` onto ``bus`` (topics ``video``, ``frame_meta``, ``telemetry``)."""

    is_replay = True
    simulated = False

    def __init__(self, recording: str | Path | Recording, *, speed: float = 1.0,
                 bus: TelemetryBus | None = None, playing: bool = True) -> None:
        self.recording = recording if isinstance(recording, Recording) else open_recording(recording)
        if not self.recording.frames:
            raise ConfigError(f"recording '{self.recording.path}' has no camera frames")
        self.clock = ReplayClock(self.recording.duration_s, speed=speed, playing=playing)
        self.bus = bus or TelemetryBus()
        self._telemetry = self.recording.series.get(R.TELEMETRY.name, [])
        self._tel_times = [t for t, _ in self._telemetry]
        self._status = self.recording.series.get(R.STATUS.name, [])
        self._status_times = [t for t, _ in self._status]
        self._stop = threading.Event()
        self._publish_lock = threading.Lock()  # the player's thread and a seek publish one at a time
        self._thread: threading.Thread | None = None
        self._frame_i = -1
        self._tel_i = -1
        self._seeks = 0

    # ------------------------------------------------------------------ the page's controls
    def replay_state(self) -> dict[str, Any]:
        return {"path": str(self.recording.path), "name": self.recording.path.name,
                "duration_s": round(self.recording.duration_s, 3), "t_s": round(self.clock.now_s(), 3),
                "playing": self.clock.playing, "speed": self.clock.speed, "frames": len(self.recording.frames),
                "mode": "recorded", "open_loop": True, "complete": self.recording.complete,
                "seeks": self._seeks}

    def replay_control(self, *, playing: bool | None = None, speed: float | None = None,
                       seek_s: float | None = None) -> dict[str, Any]:
        if speed is not None:
            self.clock.set_speed(speed)
        if seek_s is not None:
            self.clock.seek(seek_s)
            self._seeks += 1
        if playing is not None:
            if playing and self.clock.now_s() >= self.recording.duration_s:
                self.clock.seek(0.0)  # play at the end starts again
            self.clock.set_playing(playing)
        self._publish_now(force=seek_s is not None)
        return self.replay_state()

    def telemetry_window(self, t0_s: float, t1_s: float) -> list[dict[str, Any]]:
        """The recorded telemetry with ``t0_s <= t <= t1_s`` (timeline seconds), for plots after a seek."""
        i, j = bisect.bisect_left(self._tel_times, t0_s), bisect.bisect_right(self._tel_times, t1_s)
        return [self._telemetry_msg(k) for k in range(i, j)]

    # ------------------------------------------------------------------ what the API reads
    def status(self) -> dict[str, Any]:
        """The recorded status at the current time (times on the timeline)."""
        now = self.clock.now_s()
        i = bisect.bisect_right(self._status_times, now) - 1
        if i < 0 and not self._status:
            raise ConfigError(f"recording '{self.recording.path}' holds no status")
        status = dict(self._status[max(i, 0)][1])
        status["t_s"] = round(now, 3)
        status["recording"] = None
        status["fault"] = status.get("fault")
        return status

    def frame_size(self) -> tuple[int, int]:
        r = self.recording.frames[0].record
        return r.width, r.height

    # A control socket's bookkeeping and heartbeats steer nothing: taken quietly, so a page (or any
    # client) that opens /ws/control on a replay gets no error, and the log no traceback.
    def control_link_opened(self, client_id: str) -> None:
        """Nothing to do: a replay has no lease to keep alive."""

    def control_link_closed(self, client_id: str) -> None:
        """Nothing to do: a replay has no lease to keep alive."""

    def heartbeat(self, client_id: str, sent_s: float | None = None) -> None:
        """Nothing to do: a replay has no lease to keep alive."""

    def tracked_box(self) -> Box | None:
        """None: the recorded boxes are drawn from the video's metadata, not tracked here."""
        return None

    # Every command that would steer or change the world is refused: the operator interface in full
    # (usvdash.operator.OperatorInterface), each one saying why.
    def select_target(self, client_id: str, box: Box) -> None:
        _refuse("select_target")

    def select_point(self, client_id: str, x_px: float, y_px: float, radius_px: float) -> Box:
        _refuse("select_point")

    def clear_target(self, client_id: str) -> None:
        _refuse("clear_target")

    def switch_tracker(self, client_id: str, name: str) -> None:
        _refuse("switch_tracker")

    def switch_controller(self, client_id: str, name: str) -> None:
        _refuse("switch_controller")

    def arm(self, client_id: str) -> None:
        _refuse("arm")

    def disarm(self, client_id: str) -> None:
        _refuse("disarm")

    def estop(self, client_id: str | None) -> None:
        _refuse("estop")

    def reset_estop(self, client_id: str, confirm: bool) -> None:
        _refuse("reset_estop")

    def acquire_lease(self, client_id: str, take_over: bool = False) -> None:
        _refuse("acquire_lease")

    def release_lease(self, client_id: str) -> None:
        _refuse("release_lease")

    def set_keep_in(self, client_id: str, keep_in: KeepInSettings) -> None:
        _refuse("set_keep_in")

    def manual(self, client_id: str, surge: float, yaw: float, sent_s: float | None = None) -> None:
        _refuse("manual")

    def environment(self) -> dict[str, Any]:
        _refuse("environment")

    def set_environment(self, client_id: str, **changes: Any) -> dict[str, Any]:
        _refuse("set_environment")

    def reset_world(self, client_id: str, seed: int | None = None) -> None:
        _refuse("reset_world")

    def truth(self) -> dict[str, Any]:
        _refuse("truth")

    # ------------------------------------------------------------------ the player's thread
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="usvdash-replay", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float | None = None) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0 if timeout_s is None else timeout_s)
        self.bus.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            self._publish_now()
            self._stop.wait(TICK_S)

    def _publish_now(self, force: bool = False) -> None:
        """Publish what is due now. Locked: else the player's thread could read the time before a
        seek and publish its old frame after the seek's, and a paused page would keep the old one."""
        with self._publish_lock:
            self._publish_due(force)

    def _publish_due(self, force: bool) -> None:
        now = self.clock.now_s()
        i = max(0, self.recording.frame_index_at(now))
        if i != self._frame_i or force:
            self._frame_i = i
            self._publish_frame(self.recording.frames[i])
        k = bisect.bisect_right(self._tel_times, now) - 1
        if k >= 0 and (k != self._tel_i or force):
            self._tel_i = k
            self.bus.publish("telemetry", self._telemetry_msg(k))

    def _telemetry_msg(self, k: int) -> dict[str, Any]:
        t, msg = self._telemetry[k]
        out = dict(msg)
        shift = t - float(msg.get("t_s", t))  # the loop's clock -> the timeline
        out["t_s"] = t
        if out.get("frame_t_s") is not None:
            out["frame_t_s"] = out["frame_t_s"] + shift
        return out

    def _publish_frame(self, f: RecordedFrame) -> None:
        r = f.record
        meta = VideoMeta(
            seq=r.seq, t_wall_s=time.time(), t_s=f.t_s, width=r.width, height=r.height, box=r.box,
            track_state=r.track_state, track_reason=r.track_reason, track_quality=r.track_state,
            track_quality_reason=r.track_reason, score=r.score, range_m=r.range_m,
            pixel_error_px=r.pixel_error_px,
        ).model_dump()
        self.bus.publish("video", pack_video_message(f.jpeg, meta))
        self.bus.publish("frame_meta", meta)
