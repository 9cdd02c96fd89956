"""``usvdash replay FILE --tracker NAME``: the live loop in the dashboard on a recording, open loop.

The operator picks the target on the replayed video and the chosen tracker (and controller) run as
they would on the boat; the boat moves as recorded, whatever they ask (the thrust goes nowhere),
and the status says so in its ``fault`` line. A seek forgets the target (the tracker's state
belongs to the frames before the jump).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from usvdash.config import Settings
from usvdash.live import LiveLoop
from usvdash.recording.reader import Recording, open_recording
from usvdash.recording.replay import ReplayBackend

OPEN_LOOP = "replay: open loop (the boat moves as recorded; the thrust goes nowhere)"


class ReplayLoop(LiveLoop):
    """A ``LiveLoop`` on a played ``ReplayBackend``, with the replay timeline's controls."""

    is_replay = True

    def __init__(self, settings: Settings, recording: str | Path | Recording, *, speed: float = 1.0) -> None:
        rec = recording if isinstance(recording, Recording) else open_recording(recording)
        self.replay_backend = ReplayBackend(rec, speed=speed)
        super().__init__(settings, backend=self.replay_backend)

    @property
    def faults(self) -> tuple[str, ...]:
        return (*super().faults, OPEN_LOOP)

    def replay_state(self) -> dict[str, Any]:
        rec, clock = self.replay_backend.recording, self.replay_backend.clock
        return {"path": str(rec.path), "name": rec.path.name, "duration_s": round(rec.duration_s, 3),
                "t_s": round(clock.now_s(), 3), "playing": clock.playing, "speed": clock.speed,
                "frames": len(rec.frames), "mode": "rerun", "tracker": self.tracker.name,
                "open_loop": True, "complete": rec.complete}

    def replay_control(self, *, playing: bool | None = None, speed: float | None = None,
                       seek_s: float | None = None) -> dict[str, Any]:
        clock = self.replay_backend.clock
        if speed is not None:
            clock.set_speed(speed)
        if seek_s is not None:
            self.perception.clear_target()
            self.supervisor.disarm("disarmed: replay seek")
            self.replay_backend.seek(seek_s)
        if playing is not None:
            if playing and clock.now_s() >= self.replay_backend.recording.duration_s:
                self.replay_backend.seek(0.0)
            clock.set_playing(playing)
        return self.replay_state()

    def telemetry_window(self, t0_s: float, t1_s: float) -> list[dict[str, Any]]:
        """None kept: the plots show this loop's own telemetry as it comes."""
        return []
