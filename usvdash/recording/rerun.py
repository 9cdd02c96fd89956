"""Run a tracker (and the whole loop behind it) again on a recording, open loop, and compare.

The loop is ``LiveLoop`` on a stepped ``ReplayBackend``: every recorded frame is perceived once, in
order; the operator's picks are applied on the frames where the recorded tracker was initialised
(``FrameRecord.init_box``); the control loop runs at ``control.rate_hz`` between frames, but its
thrust moves nothing (the boat moves as it was recorded). Settings are the recording's own when it
holds them (``usvdash`` metadata), so guidance and the supervisor behave as they did.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from usvdash.config import Settings, load_settings
from usvdash.errors import ConfigError
from usvdash.recording.reader import Recording, open_recording
from usvdash.recording.replay import ReplayBackend
from usvdash.types import Box

OPERATOR = "replay-operator"


@dataclass(frozen=True)
class Rerun:
    """Per recorded frame: the recorded box, the new tracker's box, the ground truth (NaN: none)."""

    tracker: str
    recorded_tracker: str
    seqs: np.ndarray
    recorded: np.ndarray
    replayed: np.ndarray
    truth: np.ndarray
    verdicts: tuple[str, ...]
    thrust_n: np.ndarray
    """``(K, 2)`` left, right: what the new loop would have sent (open loop), per control period."""

    def iou_with_recorded(self) -> np.ndarray:
        """IoU of replayed vs recorded boxes on the frames where the recording has a box."""
        from usvdash.bench.metrics import iou

        has = ~np.isnan(self.recorded).any(axis=1)
        rep = np.nan_to_num(self.replayed[has])
        return np.asarray(iou(rep, self.recorded[has]))

    @property
    def tracked(self) -> np.ndarray:
        """Frames (mask) from the first pick on."""
        return ~np.isnan(self.recorded).any(axis=1)


def recording_settings(recording: Recording) -> Settings:
    """The settings the recording was made with (or the defaults when it holds none)."""
    text = recording.settings_json
    if text is None:
        return load_settings()
    try:
        return Settings.model_validate_json(text)
    except ValueError as exc:
        raise ConfigError(f"recording '{recording.path}': its settings do not load here: {exc}") from None


def rerun_tracker(recording: str | Path | Recording, tracker: str | None = None, *,
                  tracker_params: dict[str, Any] | None = None, controller: str | None = None) -> Rerun:
    """Replay ``recording`` through the live loop with ``tracker`` (default: the recorded one)."""
    import cv2

    from usvdash.live import LiveLoop
    from usvdash.pipeline.trackers.switching import SwitchableTracker

    rec = recording if isinstance(recording, Recording) else open_recording(recording)
    if not rec.frames:
        raise ConfigError(f"recording '{rec.path}' has no camera frames")
    settings = recording_settings(rec)
    recorded_tracker = next((f.record.tracker for f in rec.frames if f.record.init_box), rec.frames[0].record.tracker)
    name = tracker or recorded_tracker
    params = tracker_params if tracker_params is not None else (
        settings.pipeline.tracker_params if name == settings.pipeline.tracker else {})
    if controller is not None:
        settings = settings.model_copy(update={"control": settings.control.model_copy(
            update={"controller": controller})})
    cv2.setRNGSeed(0)
    backend = ReplayBackend(rec, stepped=True)
    loop = LiveLoop(settings, backend=backend, clock=backend.now_s,
                    tracker=SwitchableTracker(name, **params), publish=False)
    loop.acquire_lease(OPERATOR)
    loop.control_link_opened(OPERATOR)
    dt_s = 1.0 / settings.control.rate_hz
    boxes: dict[int, list[float]] = {}
    verdicts: dict[int, str] = {}
    thrust: list[tuple[float, float]] = []
    index = {id(f): i for i, f in enumerate(rec.frames)}
    frames = backend.replay_frames
    while not frames.ended:
        while (due := frames.peek()) is not None:
            if due.record.init_box is not None:
                loop.select_target(OPERATOR, Box(*due.record.init_box))
            out = loop.perceive_once()
            assert out is not None
            i = index[id(due)]
            if out.track is not None and out.track.box is not None:
                boxes[i] = list(out.track.box.as_tuple())
            verdicts[i] = out.verdict
        loop.heartbeat(OPERATOR)
        control = loop.control_once(dt_s)
        thrust.append((control.thrust.left_n, control.thrust.right_n))
    loop.stop()
    n = len(rec.frames)
    nan4 = [np.nan] * 4
    return Rerun(
        tracker=name, recorded_tracker=recorded_tracker,
        seqs=np.array([f.record.seq for f in rec.frames]),
        recorded=np.array([f.record.box if f.record.box is not None and f.record.track_state != "none"
                           else nan4 for f in rec.frames], dtype=float),
        replayed=np.array([boxes.get(i, nan4) for i in range(n)], dtype=float),
        truth=np.array([f.record.truth_box or nan4 for f in rec.frames], dtype=float),
        verdicts=tuple(verdicts.get(i, "none") for i in range(n)),
        thrust_n=np.array(thrust, dtype=float).reshape(-1, 2),
    )
