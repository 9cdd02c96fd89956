"""A recording as the loop's world: frames, navigation and a clock that plays, pauses and seeks.

``ReplayBackend`` is a ``WorldBackend`` whose clock is the recording's timeline (seconds from its
first message). It runs open loop: the thrust the loop computes goes to ``OpenLoopActuator``, which
keeps it for comparison and moves nothing, so the recorded boat moves as it did, whatever the new
tracker or controller asks. Two clock modes:

- stepped (tests, ``usvdash bench``, re-running a tracker): time moves only by ``advance(dt_s)``
  (each control period) or ``seek``; the frame source then returns every frame, in order;
- played (``usvdash replay``): wall time times ``speed``; the frame source returns the newest due
  frame (never queues), and holds the last one at the end instead of ending.

``RecordingFrames`` and ``RecordingNav`` are also registered as the frame source and navigation
source ``recording`` (``pipeline.source_params: {path: FILE}``), each played on its own wall clock.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from usvdash.control.actuators.registry import Actuator
from usvdash.errors import ConfigError
from usvdash.pipeline.nav.base import NavSource
from usvdash.pipeline.sources.base import FrameSource, SourceBase
from usvdash.recording.reader import RecordedFrame, Recording, open_recording
from usvdash.recording.schemas import NO_RETURN_M
from usvdash.types import Box, CameraFrame, CameraIntrinsics, LaserScan, NavState, Thrust


class ReplayClock:
    """The recording's timeline in seconds; stepped, or played at ``speed`` times the wall clock."""

    def __init__(self, end_s: float, *, stepped: bool = False, speed: float = 1.0, playing: bool = True) -> None:
        self.end_s = end_s
        self.stepped = stepped
        self._lock = threading.Lock()
        self._base_s = 0.0
        self._base_wall = time.monotonic()
        self._speed = _check_speed(speed)
        self._playing = playing

    def now_s(self) -> float:
        with self._lock:
            return self._now_locked()

    def _now_locked(self) -> float:
        if self.stepped or not self._playing:
            return self._base_s
        t = self._base_s + (time.monotonic() - self._base_wall) * self._speed
        return min(t, self.end_s)

    def advance(self, dt_s: float) -> None:
        if self.stepped:
            with self._lock:
                self._base_s += dt_s

    def seek(self, t_s: float) -> None:
        if not math.isfinite(t_s):
            raise ConfigError(f"seek time must be a finite number of seconds, got {t_s!r}")
        with self._lock:
            self._base_s = min(max(0.0, t_s), self.end_s)
            self._base_wall = time.monotonic()

    def set_playing(self, playing: bool) -> None:
        with self._lock:
            self._base_s, self._base_wall = self._now_locked(), time.monotonic()
            self._playing = playing

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self._base_s, self._base_wall = self._now_locked(), time.monotonic()
            self._speed = _check_speed(speed)

    @property
    def playing(self) -> bool:
        return self._playing and (self.stepped or self.now_s() < self.end_s)

    @property
    def speed(self) -> float:
        return self._speed


def _check_speed(speed: float) -> float:
    if not (isinstance(speed, int | float) and math.isfinite(speed) and 0.05 <= speed <= 20):
        raise ConfigError(f"replay speed must be in [0.05, 20], got {speed!r}")
    return float(speed)


def _load(path_or_recording: str | Path | Recording) -> Recording:
    if isinstance(path_or_recording, Recording):
        return path_or_recording
    return open_recording(path_or_recording)


class RecordingFrames(SourceBase):
    """The recorded camera frames (JPEG-decoded), with their intrinsics and ground truth.

    Args:
        path: the recording (or a loaded ``Recording``).
        clock: the timeline; default: its own, played at ``speed`` from the first ``read``.
        every_frame: return every frame in order (stepped replays) instead of the newest due one.
        hold_at_end: never end (the dashboard keeps the last frame and can seek back).
    """

    def __init__(self, path: str | Path | Recording, *, clock: ReplayClock | None = None,
                 every_frame: bool = False, hold_at_end: bool = False, speed: float = 1.0) -> None:
        super().__init__()
        self.recording = _load(path)
        if not self.recording.frames:
            raise ConfigError(f"recording '{self.recording.path}' has no camera frames")
        self.clock = clock or ReplayClock(self.recording.duration_s, speed=speed)
        self.every_frame, self.hold_at_end = every_frame, hold_at_end
        self._next = 0  # every_frame: the next frame to give
        self._last = -1  # newest-frame mode: the last frame given

    def peek(self) -> RecordedFrame | None:
        """The frame ``read`` would give now, without giving it (None: none due)."""
        i = self._due()
        return self.recording.frames[i] if i is not None else None

    def _due(self) -> int | None:
        now = self.clock.now_s()
        frames = self.recording.frames
        if self.every_frame:
            if self._next < len(frames) and frames[self._next].t_s <= now + 1e-9:
                return self._next
            return None
        i = self.recording.frame_index_at(now + 1e-9)
        return i if i >= 0 and i != self._last else None

    def read(self) -> CameraFrame | None:
        if self.closed:
            return None
        i = self._due()
        if i is None:
            return None
        if self.every_frame:
            self._next = i + 1
        self._last = i
        return to_camera_frame(self.recording.frames[i])

    def rewind(self, index: int = 0) -> None:
        """Every-frame mode: give frames again from ``index`` (after a seek)."""
        self._next, self._last = index, index - 1

    @property
    def ended(self) -> bool:
        if self.closed:
            return True
        if self.hold_at_end:
            return False
        n = len(self.recording.frames)
        return (self._next >= n) if self.every_frame else (self._last == n - 1)


def to_camera_frame(f: RecordedFrame) -> CameraFrame:
    r = f.record
    k = CameraIntrinsics(r.width, r.height, r.fx_px, r.fy_px, r.cx_px, r.cy_px)
    truth = Box(*r.truth_box) if r.truth_box is not None else None
    vis: Any = r.truth_visibility
    return CameraFrame(image=f.image(), t_s=f.t_s, intrinsics=k, gt_box=truth, visibility=vis)


class RecordingNav:
    """The recorded navigation: the newest sample at or before the time asked, aged to it."""

    def __init__(self, path: str | Path | Recording, *, clock: ReplayClock | None = None) -> None:
        self.recording = _load(path)
        self.clock = clock

    def read(self, now_s: float) -> NavState:
        t = self.clock.now_s() if self.clock is not None and not self.clock.stepped else now_s
        sample = self.recording.nav_sample_at(t)
        if sample is None:
            return NavState(t_s=now_s, psi_rad=0.0, fault="recording: no navigation recorded yet")
        t_rec, rec = sample
        age = max(0.0, t - t_rec)
        ages: Any = tuple((k, v + age) for k, v in rec.ages_s.items())
        return NavState(
            t_s=now_s, psi_rad=rec.psi_rad, r_rad_s=rec.r_rad_s, roll_rad=rec.roll_rad,
            pitch_rad=rec.pitch_rad, u_m_s=rec.u_m_s, sog_m_s=rec.sog_m_s, x_m=rec.x_m, y_m=rec.y_m,
            range_m=rec.range_m, range_bearing_rad=rec.range_bearing_rad,
            obstacles=tuple((o[0], o[1]) for o in rec.obstacles), ages_s=ages, fault=rec.fault,
            scan=self._scan(t, now_s))

    def _scan(self, t_s: float, now_s: float) -> LaserScan | None:
        """The recorded sweep at ``t_s``, stamped on the loop's clock (beams without a return: NaN)."""
        found = self.recording.scan_at(t_s)
        if found is None:
            return None
        t_rec, msg = found
        ranges = np.asarray(msg["ranges"], dtype=np.float64)  # float64: a no-return beam is 1e39
        hit = np.asarray(msg["intensities"], dtype=np.float64) > 0 if msg["intensities"] else \
            (ranges > 0) & (ranges < NO_RETURN_M)
        span = float(msg["end_angle"]) - float(msg["start_angle"])
        step = span / (ranges.size - 1) if ranges.size > 1 and span > 0 else 2.0 * math.pi
        return LaserScan(t_s=now_s - max(0.0, t_s - t_rec), angle_min_rad=float(msg["start_angle"]),
                         angle_step_rad=step, ranges_m=np.where(hit, ranges, np.nan).astype(np.float32),
                         range_min_m=0.0, range_max_m=math.inf)

    def close(self) -> None:
        """Nothing to release."""


class OpenLoopActuator:
    """Keeps the thrust the loop would send; a replay moves nothing."""

    def __init__(self) -> None:
        self.last = Thrust.zero()
        self.sent = 0

    def send(self, thrust: Thrust) -> None:
        self.last = thrust
        self.sent += 1

    def stop(self) -> None:
        self.last = Thrust.zero()


class ReplayBackend:
    """A recording as the world (open loop). See the module's docstring for the two clock modes."""

    is_simulated = False
    open_loop = True

    def __init__(self, recording: str | Path | Recording, *, stepped: bool = False, speed: float = 1.0) -> None:
        self.recording = _load(recording)
        self.clock = ReplayClock(self.recording.duration_s, stepped=stepped, speed=speed)
        self.replay_frames = RecordingFrames(self.recording, clock=self.clock, every_frame=stepped,
                                             hold_at_end=not stepped)
        self.frames: FrameSource = self.replay_frames
        self.nav: NavSource = RecordingNav(self.recording, clock=self.clock)
        self.open_loop_actuator = OpenLoopActuator()
        self.actuator: Actuator = self.open_loop_actuator

    def now_s(self) -> float:
        return self.clock.now_s()

    def advance(self, thrust: Thrust, dt_s: float) -> None:
        self.clock.advance(dt_s)

    def seek(self, t_s: float) -> None:
        """Jump on the timeline; the frame at ``t_s`` is given again, then (stepped) the ones after."""
        self.clock.seek(t_s)
        self.replay_frames.rewind(max(0, self.recording.frame_index_at(self.clock.now_s())))

    def close(self) -> None:
        self.actuator.stop()
        self.frames.close()
        self.nav.close()
