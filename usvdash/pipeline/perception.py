"""Perception: a frame -> tracker -> loss verdict -> guidance, once per camera frame.

The verdict is what the supervisor gates on (``TrackingHealth``): ``none`` (no target picked),
``tracking``, ``doubtful`` (the loss detector saw a bad frame), ``lost``. While lost, guidance gets
no box and coasts on its target filter, so a tracker that jumps confidently onto a patch of sea
never steers the boat there. A lost track comes back only when the loss detector has seen it
consistent again AND the box lies where the target filter expects the target (within
``gate_rad + gate_growth_rad_s * time lost`` of the predicted bearing): a look-alike elsewhere is
not the target.

While lost, the range sensor may still hold the target (``range_fix``, the avoidance layer's LiDAR
track of it): guidance then follows that track (mode ``range``), so a detour that swung the
camera off the target turns the bow back to it; the verdict stays ``lost`` until the camera
confirms the target where the track says it is. The same track checks the camera while it
tracks: a box that stays off the moving LiDAR track of the target (more than ``range_gate_rad``
plus the track's angular half-width, ``range_disagree_frames`` frames in a row) is on something
else, and the target is lost (a template tracker keeps a confident score on a wave or another
boat once the target has left the frame).

A template tracker that has lost the target does not find it again once it is far from where it
was lost: its search window stays there. So while lost, when that LiDAR track puts the target
inside the frame and the box is off it, the tracker is re-aimed: restarted on a box at the
track's bearing, sized from the operator's pick scaled by the ranges (the pick's over now; the
row likewise from the optical axis), if the patch there looks like the picked target (hue-saturation
histograms, ``reaim_min_similarity``; the best of three rows half a box apart), at most every
``reaim_every_s``. The pick, not the tracker's last box: that one may have drifted off the boat
before the loss was declared. The restart is a candidate like any other: it counts only after the
loss detector's consistent frames, where the target filter expects the target, and on the LiDAR
track.

Thread safety: ``select_target``/``clear_target`` come from the API's thread, ``step`` from the
perception thread; a generation number makes sure a pick that was pending when the operator
cleared the target is dropped, never applied after the clear.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

from usvdash.pipeline.guidance import Guidance, GuidanceOutput, RangeFix, bearing_pixel_x, pixel_bearing
from usvdash.pipeline.trackers.loss import Appearance
from usvdash.pipeline.trackers.switching import SwitchableTracker
from usvdash.types import Box, CameraFrame, CameraIntrinsics, NavState, TrackResult, Verdict, wrap_angle

log = logging.getLogger(__name__)



@dataclass(frozen=True)
class ReacquireParams:
    """How close to the predicted bearing a re-acquired box must be to count as the target."""

    gate_rad: float = 0.1
    gate_growth_rad_s: float = 0.05
    range_gate_rad: float = 0.2
    """A tracked box this far (plus the track's half-width) off the LiDAR's track of the target disagrees."""
    range_disagree_frames: int = 6
    """This many disagreeing frames in a row: the box is on something else, the target is lost."""
    reaim: bool = True
    """While lost, restart the tracker where the LiDAR's track of the target lies in the frame."""
    reaim_every_s: float = 0.5
    """At most one restart this often: the tracker gets the frames to prove the new box."""
    reaim_min_similarity: float = 0.45
    """The patch there must look this much like the picked target (1 - Bhattacharyya distance of
    hue-saturation histograms). In the simulator the target scores 0.22-0.63 at worst (median
    0.66-0.78) against its pick, the sea beside it at most 0.40."""
    reaim_edge_frac: float = 0.05
    """The restarted box keeps this fraction of the frame's width from either edge."""

    def __post_init__(self) -> None:
        for name in ("gate_rad", "gate_growth_rad_s", "range_gate_rad", "reaim_every_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"ReacquireParams.{name} must be a finite number >= 0, got {value!r}")
        if self.range_disagree_frames < 1:
            raise ValueError(f"ReacquireParams.range_disagree_frames must be >= 1, got {self.range_disagree_frames!r}")
        if not 0.0 <= self.reaim_min_similarity <= 1.0:
            raise ValueError(
                f"ReacquireParams.reaim_min_similarity must be in [0, 1], got {self.reaim_min_similarity!r}")
        if not 0.0 <= self.reaim_edge_frac < 0.5:
            raise ValueError(f"ReacquireParams.reaim_edge_frac must be in [0, 0.5), got {self.reaim_edge_frac!r}")


@dataclass
class _Pick:
    """What the operator picked, for re-aiming: its look, its box, and the LiDAR's range to it
    (from the first frame the camera and the LiDAR agree on it)."""

    appearance: Appearance
    box: Box
    range_m: float | None = None


@dataclass(frozen=True)
class Perceived:
    """One frame's result. ``stamp_s`` is the frame's capture time on the loop's clock."""

    seq: int
    stamp_s: float
    intrinsics: CameraIntrinsics
    track: TrackResult | None
    verdict: Verdict
    reason: str | None
    guidance: GuidanceOutput
    lost_for_s: float
    confirmed_frames: int
    tracker_ms: float
    crashed: str | None = None
    """The tracker raised on this frame: the message (the live core disarms and reports it)."""
    truth_box: Box | None = None
    """The simulator's ground truth for this frame (trials score against it); None elsewhere."""
    truth_visibility: str | None = None
    pick: int = 0
    """Which operator pick this frame's target is (1, 2, ...): a new pick is a new boat."""

    @property
    def frame_size(self) -> tuple[int, int]:
        return self.intrinsics.width_px, self.intrinsics.height_px


class Perception:
    """The tracker, the loss verdict and guidance for one target."""

    def __init__(
        self, tracker: SwitchableTracker, guidance: Guidance, params: ReacquireParams | None = None,
    ) -> None:
        self.tracker = tracker
        self.guidance = guidance
        self.params = params or ReacquireParams()
        self._lock = threading.Lock()
        self._generation = 0
        self._pending: tuple[int, Box] | None = None
        self._selected = False
        self._initialising = False  # a pick taken from _pending, its tracker init not done yet
        self._crashed: str | None = None
        self._seq = 0
        self._picks = 0
        self._pick: _Pick | None = None
        self._reset_track_state()

    def _reset_track_state(self) -> None:
        self._lost_since_s: float | None = None
        self._confirmed = 0
        self._disagree = 0
        self._reaimed_s = -math.inf
        self.reaims = 0  # restarts on the LiDAR's track since the pick (for trials and tests)

    # ------------------------------------------------------------------ operator side
    def select_target(self, box: Box) -> None:
        """Initialise the tracker on ``box`` (pixels of the current frame) at the next frame."""
        with self._lock:
            self._pending = (self._generation, box)

    def clear_target(self) -> None:
        """Forget the target now; a pick still pending is dropped with it."""
        with self._lock:
            self._generation += 1
            self._pending = None
            self._initialising = False
            self._selected = False
            self._crashed = None

    @property
    def target_selected(self) -> bool:
        with self._lock:
            return self._selected or self._pending is not None or self._initialising

    # ------------------------------------------------------------------ the perception thread
    def step(self, frame: CameraFrame, stamp_s: float, nav: NavState, *, range_fix: RangeFix | None = None,
             detour_fix: RangeFix | None = None) -> Perceived:
        """Track on ``frame`` (captured at ``stamp_s``) and run guidance with ``nav``.

        ``range_fix``: the range sensor's newest fix of the target (None: no range sensor or no
        fix); ``detour_fix``: where the target should be while the avoidance layer's way round an
        obstacle has the camera off it (None: no detour). Both are values the loop passes in.
        """
        with self._lock:
            pending, self._pending = self._pending, None
            generation, selected, crashed = self._generation, self._selected, self._crashed
            # a pick being taken is still selected: a status read during the tracker's init says so
            self._initialising = pending is not None and pending[0] == generation
        started = time.perf_counter()
        track: TrackResult | None = None
        crash: str | None = None
        if pending is not None and pending[0] == generation:
            try:
                self.tracker.init(frame.image, pending[1])
                track = TrackResult(pending[1], self.tracker.pick_score, True)  # a pick on open water: capped
            except Exception as exc:  # a bad pick or a broken tracker: report, never steer
                log.exception("tracker init failed")
                crash = f"tracker {self.tracker.name}: {exc}"
            with self._lock:
                if self._generation == generation:  # not cleared meanwhile
                    self._selected, self._crashed = crash is None, crash
                    selected, crashed = self._selected, crash
                    self._initialising = False
            self.guidance.reset()
            self._reset_track_state()
            self._pick = _Pick(Appearance(frame.image, pending[1]), pending[1]) if crash is None else None
            self._picks += 1
        elif selected and crashed is None:
            try:
                track = self.tracker.update(frame.image)
            except Exception as exc:  # a crashing tracker must never leave thrust on
                log.exception("tracker failed")
                crash = f"tracker {self.tracker.name}: {exc}"
                with self._lock:
                    if self._generation == generation:
                        self._crashed = crashed = crash
        tracker_ms = (time.perf_counter() - started) * 1000.0
        fix = range_fix if selected else None
        verdict, reason = self._verdict(selected, crashed, track, frame.intrinsics, nav, stamp_s, fix)
        off = self._box_off_range_track(track, fix, frame.intrinsics, nav, stamp_s) \
            if verdict in ("tracking", "doubtful") else None
        if off is not None:
            verdict, reason = self._lose(stamp_s, "the box is off the LiDAR's track of the target")
            self.guidance.follow_range_fix(off, stamp_s)  # the filter followed the box: start it on the track
        pick = self._pick
        if pick is not None and pick.range_m is None and verdict == "tracking" and fix is not None \
                and fix.moving and fix.fresh(stamp_s) and not self._off(track, fix, frame.intrinsics, nav, stamp_s):
            pick.range_m = fix.range_m
        if verdict == "lost" and crashed is None:
            try:
                if self._reaim(frame, track, fix, nav, stamp_s):
                    reason = "the tracker was restarted on the LiDAR's track of the target"
            except Exception as exc:  # a tracker that cannot restart is a crashed tracker: never steer
                log.exception("tracker restart failed")
                crash = f"tracker {self.tracker.name}: {exc}"
                with self._lock:
                    if self._generation == generation:
                        self._crashed = crash
        steer = track if verdict in ("tracking", "doubtful") else None
        lost = verdict == "lost"
        out = self.guidance.update(steer if selected else None, nav, stamp_s, frame.intrinsics,
                                   fix if lost else None,
                                   detour=detour_fix if lost else None)
        self._seq += 1
        lost_for = 0.0 if self._lost_since_s is None else max(0.0, stamp_s - self._lost_since_s)
        return Perceived(
            seq=self._seq, stamp_s=stamp_s, intrinsics=frame.intrinsics, track=track,
            verdict=verdict, reason=reason, guidance=out, lost_for_s=lost_for,
            confirmed_frames=self._confirmed, tracker_ms=tracker_ms, crashed=crash,
            truth_box=frame.gt_box, truth_visibility=frame.visibility, pick=self._picks,
        )

    def _verdict(
        self, selected: bool, crashed: str | None, track: TrackResult | None,
        intrinsics: CameraIntrinsics, nav: NavState, stamp_s: float, fix: RangeFix | None,
    ) -> tuple[Verdict, str | None]:
        if not selected:
            self._reset_track_state()
            return "none", None
        if crashed is not None:
            return self._lose(stamp_s, crashed)
        if self.tracker.lost:
            return self._lose(stamp_s, self.tracker.lost_reason)
        if self._lost_since_s is not None:  # the detector is happy again: is it the target?
            if not self._where_expected(track, intrinsics, nav, stamp_s):
                return self._lose(stamp_s, "re-acquired box is not where the target should be")
            if self._off(track, fix, intrinsics, nav, stamp_s):
                return self._lose(stamp_s, "re-acquired box is off the LiDAR's track of the target")
            self._lost_since_s = None
        if self.tracker.doubtful:
            self._confirmed = 0
            return "doubtful", "low score or low similarity"
        self._confirmed += 1
        return "tracking", None

    def _reaim(
        self, frame: CameraFrame, track: TrackResult | None, fix: RangeFix | None, nav: NavState, stamp_s: float,
    ) -> bool:
        """Restart the tracker where the LiDAR's track of the target lies in the frame (module docstring)."""
        p, pick = self.params, self._pick
        if not p.reaim or fix is None or pick is None or pick.range_m is None:
            return False
        if stamp_s - self._reaimed_s < p.reaim_every_s or not (fix.moving and fix.fresh(stamp_s)):
            return False
        if track is not None and track.box is not None and not self._off(track, fix, frame.intrinsics, nav, stamp_s):
            return False  # the box is on the track already: the loss detector decides
        intr = frame.intrinsics
        scale = min(max(pick.range_m / max(fix.range_m, 0.1), 0.25), 4.0)
        w, h = pick.box.w * scale, pick.box.h * scale
        cy = intr.cy_px + (pick.box.center[1] - intr.cy_px) * scale
        x = bearing_pixel_x(wrap_angle(fix.bearing_world_rad - nav.psi_rad), cy, intr, nav.roll_rad, nav.pitch_rad)
        edge_px = p.reaim_edge_frac * intr.width_px + w / 2.0
        if x is None or not edge_px <= x <= intr.width_px - edge_px:
            return False
        self._reaimed_s = stamp_s
        rows = [cy + dy for dy in (0.0, -h / 2.0, h / 2.0) if h / 2.0 <= cy + dy <= intr.height_px - h / 2.0]
        scored = [(pick.appearance.similarity(frame.image, box), box)
                  for box in (Box(x - w / 2.0, row - h / 2.0, w, h) for row in rows)]
        if not scored:
            return False
        similarity, box = max(scored, key=lambda sb: sb[0])
        if similarity < p.reaim_min_similarity:
            return False
        self.tracker.reaim(frame.image, box)
        self.reaims += 1
        log.info("target lost: tracker restarted on the LiDAR's track at (%.0f, %.0f) px, similarity %.2f",
                 *box.center, similarity)
        return True

    def _lose(self, stamp_s: float, reason: str | None) -> tuple[Verdict, str | None]:
        if self._lost_since_s is None:
            self._lost_since_s = stamp_s
        self._confirmed = 0
        return "lost", reason

    def _box_off_range_track(
        self, track: TrackResult | None, fix: RangeFix | None, intrinsics: CameraIntrinsics, nav: NavState,
        stamp_s: float,
    ) -> RangeFix | None:
        """``fix`` once the box has been off that moving LiDAR track of the target long enough, else None."""
        off = self._off(track, fix, intrinsics, nav, stamp_s)
        self._disagree = self._disagree + 1 if off else 0
        return fix if off and self._disagree >= self.params.range_disagree_frames else None

    def _off(
        self, track: TrackResult | None, fix: RangeFix | None, intrinsics: CameraIntrinsics, nav: NavState,
        stamp_s: float,
    ) -> bool:
        """Whether the box lies off a fresh, moving LiDAR track of the target on this frame."""
        if track is None or track.box is None or fix is None or not fix.moving or not fix.fresh(stamp_s):
            return False
        cx, cy = track.box.center
        bearing = nav.psi_rad + pixel_bearing(cx, cy, intrinsics, nav.roll_rad, nav.pitch_rad)
        half_width = math.atan2(fix.radius_m, max(fix.range_m, 1e-6))
        return abs(wrap_angle(bearing - fix.bearing_world_rad)) > self.params.range_gate_rad + half_width

    def _where_expected(
        self, track: TrackResult | None, intrinsics: CameraIntrinsics, nav: NavState, stamp_s: float
    ) -> bool:
        if track is None or track.box is None:
            return False
        predicted = self.guidance.filter.estimate(stamp_s)
        if predicted is None or self._lost_since_s is None:
            return True  # nothing to compare with
        cx, cy = track.box.center
        bearing = nav.psi_rad + pixel_bearing(cx, cy, intrinsics, nav.roll_rad, nav.pitch_rad)
        gate = self.params.gate_rad + self.params.gate_growth_rad_s * (stamp_s - self._lost_since_s)
        return abs(wrap_angle(bearing - predicted.bearing_world_rad)) <= gate
