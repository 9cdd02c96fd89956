"""The recorder: the live loop hands it each frame and control period; its own thread writes MCAP.

The loop's side (``frame``, ``period``, ``command``) only puts a tuple of frozen values on a
bounded queue (``put_nowait``), so recording never slows the loop; when the queue is full the
item is dropped and counted (``stats()``, shown in the status). The recorder's thread turns the
items into messages (JSON, JPEG when the loop did not encode one), polls the supervisor's
events and the status, and writes them through a ``RotatingWriter``. A failing disk stops the
recording (``stats().error``), never the loop.

Log times: the loop's clock shifted onto Unix time at the start; when the clock jumps back (the
simulator restarted), the shift grows so the file's times stay increasing.
"""

from __future__ import annotations

import base64
import contextlib
import json
import logging
import math
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from usvdash.config import RecordingSettings
from usvdash.mavlink.frames import local_enu_to_latlon
from usvdash.payloads import Status, Telemetry
from usvdash.pipeline.encode import decode_video_message
from usvdash.recording import records as R
from usvdash.recording.geo import areas_geojson, location_fix
from usvdash.recording.records import EventRecord, FrameRecord
from usvdash.recording.schemas import LINE_LOOP, NO_RETURN_M
from usvdash.recording.writer import RotatingWriter
from usvdash.types import LaserScan, NavState, Setpoint, Thrust, Wrench

log = logging.getLogger(__name__)

RESET_JUMP_S = 1.0
"""A loop clock this far behind the newest time seen is a restart, not two threads' jitter."""

SCENE_INTERVAL_S = 0.1
"""The 3D scene's poses are kept at 10 Hz (the control loop runs at 50): on a 0.1 s grid of the
loop's clock, so 50 Hz samples give exactly every fifth one (a gap of >= 0.1 s since the last one
would skip the sample that lands a rounding error short, and give 8-9 Hz)."""

AREAS_EVERY_S = 10.0
"""``/map/areas`` (keep-in, the autopilot's fence) at least this often, and whenever it changes."""

CAMERA_FRAME = "camera"
"""The image's frame: optical axes (x right, y down, z forward) on the USV's mast."""

_OPTICAL_IN_BODY = {"x": -0.5, "y": 0.5, "z": -0.5, "w": 0.5}
"""Rotation from the body frame (x forward, y left, z up) to the camera's optical frame."""

FINISH_SHARE = 0.6
"""Of a close's time, the share spent writing what is queued; the rest finishes the file."""

RESTART_GAP_S = 0.001
"""After a restart, the recording's time goes on this long after the newest time before it."""

_COLORS = {"tracking": (0.1, 0.9, 0.2, 1.0), "doubtful": (1.0, 0.8, 0.0, 1.0), "lost": (1.0, 0.2, 0.2, 1.0),
           "none": (0.6, 0.6, 0.6, 1.0)}


Tap = Callable[[str, int, bytes], None]
"""Gets every recorded message: ``(topic, log_time_ns, JSON bytes)``."""


@dataclass(frozen=True)
class RecorderStats:
    """What the recorder did so far (the status shows it)."""

    path: str | None
    files: int
    messages: int
    bytes: int
    offered: dict[str, int]
    dropped: dict[str, int]
    error: str | None

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


@dataclass(frozen=True)
class PeriodItem:
    t_s: float
    nav: NavState | None
    setpoint: Setpoint | None
    frame_t_s: float | None
    controller: str
    wrench: Wrench | None
    thrust: Thrust
    mode: str
    reason: str
    saturated: bool
    telemetry: dict[str, Any] | None = None


@dataclass
class _Clock:
    """Loop seconds -> Unix nanoseconds, kept increasing across restarts of the loop's clock."""

    epoch_ns: int
    newest_s: float = -float("inf")
    shift_ns: int = 0

    def to_ns(self, t_s: float) -> int:
        if t_s < self.newest_s - RESET_JUMP_S:
            self.shift_ns += int(round((self.newest_s - t_s + RESTART_GAP_S) * 1e9))
            self.newest_s = t_s
        self.newest_s = max(self.newest_s, t_s)
        return self.epoch_ns + self.shift_ns + int(round(t_s * 1e9))


@dataclass
class _Counts:
    offered: Counter[str] = field(default_factory=Counter)
    dropped: Counter[str] = field(default_factory=Counter)


class Recorder:
    """Records one run to MCAP on its own thread.

    Args:
        settings: the ``recording`` section (folder, rotation, retention, queue, flushing).
        kind: what runs (``serve``, ``trial``): the start of every file name.
        now_s: the loop's clock (the backend's ``now_s``); log times are on it.
        metadata: extra key/values for the file's ``usvdash`` metadata record.
        status: called at ``status_interval_s`` on the recorder's thread (``LiveLoop.status``).
        events: called on the recorder's thread; the supervisor's ``(t_s, text)`` events.
        jpeg_quality: for frames the loop hands over unencoded.
        folder: overrides ``settings.folder``.
        files: write MCAP files (False: only the taps get the messages, e.g. ``serve --foxglove --no-record``).
        taps: also called with every message ``(topic, log_time_ns, data)`` on the recorder's thread
            (the Foxglove live server); closed with the recorder when they have ``close()``.
        blocking: a full queue makes the loop wait instead of dropping (trials, which run on the
            simulator's clock and must keep every frame; never for a live loop).
        camera_height_m: the camera above the USV's origin (``/tf``: ``usv -> camera``).
    """

    def __init__(
        self,
        settings: RecordingSettings,
        *,
        kind: str,
        now_s: Callable[[], float],
        metadata: dict[str, str] | None = None,
        status: Callable[[], dict[str, Any]] | None = None,
        events: Callable[[], list[tuple[float, str]]] | None = None,
        jpeg_quality: int = 80,
        folder: Path | None = None,
        files: bool = True,
        taps: Sequence[Tap] = (),
        blocking: bool = False,
        camera_height_m: float = 0.6,
    ) -> None:
        self.settings = settings
        self.camera_height_m = camera_height_m
        self._queue: queue.Queue[tuple[str, int, Any]] = queue.Queue(maxsize=settings.queue_size)
        self._clock = _Clock(time.time_ns() - int(round(now_s() * 1e9)))
        self._status, self._events = status, events
        self.jpeg_quality = jpeg_quality
        self._writer = RotatingWriter(
            Path(folder or settings.folder), f"usvdash-{kind}", R.TOPICS,
            max_file_bytes=settings.max_file_bytes, max_file_s=settings.max_file_s,
            max_total_bytes=settings.max_total_bytes, max_files=settings.max_files,
            flush_interval_s=settings.flush_interval_s, metadata={"kind": kind, **(metadata or {})},
        )
        self._files = files
        self._blocking = blocking
        self._taps = tuple(taps)
        self._scene_due_s: float | None = None
        self._scan_t_s: float | None = None
        self._counts = _Counts()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._write_until_s = float("inf")
        self._error: str | None = None
        self._last_event: tuple[float, str] | None = None
        self._status_due_s = 0.0
        self._datum: tuple[float, float] | None = None  # the chart's datum, from the status
        self._areas: tuple[str, float] | None = None  # the last /map/areas written, and when
        self._thread = threading.Thread(target=self._run, name="usvdash-recorder", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ the loop's side
    def frame(self, record: FrameRecord, *, video_message: bytes | None = None, jpeg: bytes | None = None,
              image: np.ndarray | None = None) -> None:
        """One perceived frame: its JPEG, or the video socket's message (its JPEG is kept), or the image."""
        self._offer("frame", (record, video_message if jpeg is None else None, jpeg, image))

    def period(self, item: PeriodItem) -> None:
        """One control period."""
        self._offer("period", item)

    def command(self, t_s: float, client_id: str | None, command: str, data: dict[str, Any] | None = None) -> None:
        """An operator command the loop accepted."""
        text = f"{client_id or 'operator'}: {command}"
        self._offer("command", EventRecord(t_s=t_s, source="operator", text=text, client_id=client_id,
                                           command=command, data=data))

    def _offer(self, kind: str, payload: Any) -> None:
        with self._lock:
            self._counts.offered[kind] += 1
        if self._stop.is_set():
            with self._lock:
                self._counts.dropped[kind] += 1
            return
        try:
            if self._blocking:
                self._queue.put((kind, time.time_ns(), payload))
            else:
                self._queue.put_nowait((kind, time.time_ns(), payload))
        except queue.Full:
            with self._lock:
                self._counts.dropped[kind] += 1

    # ------------------------------------------------------------------ status and shutdown
    def stats(self) -> RecorderStats:
        w = self._writer
        with self._lock:
            offered, dropped = dict(self._counts.offered), dict(self._counts.dropped)
        return RecorderStats(
            path=str(w.path) if w.path else None, files=len(w.files), messages=w.messages,
            bytes=w.bytes_written + w.current_bytes, offered=offered, dropped=dropped, error=self._error)

    @property
    def files(self) -> list[Path]:
        return list(self._writer.files)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic, all files together."""
        return dict(self._writer.counts)

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, finish the file, stop the thread, within ``timeout_s``: what is
        still queued after ``FINISH_SHARE`` of it is dropped (counted), so the file is finished."""
        self._write_until_s = time.monotonic() + FINISH_SHARE * timeout_s
        self._stop.set()
        self._thread.join(timeout_s)

    # ------------------------------------------------------------------ the recorder's thread
    def _run(self) -> None:
        try:
            while True:
                try:
                    kind, publish_ns, payload = self._queue.get(timeout=0.05)
                except queue.Empty:
                    if self._stop.is_set():
                        break
                else:
                    if self._stop.is_set() and time.monotonic() > self._write_until_s:
                        self._drop_queued(kind)  # out of time: finish the file with what it has
                        break
                    self._guarded(self._write_item, kind, publish_ns, payload)
                self._guarded(self._poll)
                self._guarded(self._writer.tick)
        finally:
            if self._files:
                self._guarded(self._write_stats)
                self._guarded(self._writer.close)
            for tap in self._taps:
                close = getattr(tap, "close", None)
                if callable(close):
                    close()

    def _drop_queued(self, kind: str) -> None:
        kinds = [kind]
        with contextlib.suppress(queue.Empty):
            while True:
                kinds.append(self._queue.get_nowait()[0])
        with self._lock:
            for k in kinds:
                self._counts.dropped[k] += 1

    def _guarded(self, fn: Callable[..., None], *args: Any) -> None:
        if self._error is not None:
            return
        try:
            fn(*args)
        except Exception as exc:  # a full disk stops the recording, never the loop
            log.exception("recording failed; no more messages are written")
            self._error = f"recording: {exc}"

    def _writer_write(self, topic: str, log_ns: int, publish_ns: int, data: bytes) -> None:
        if self._files:
            self._writer.write(topic, log_ns, publish_ns, data)
        else:
            self._writer.counts[topic] += 1
            self._writer.messages += 1
        for tap in self._taps:
            try:
                tap(topic, log_ns, data)
            except Exception:  # a live viewer's trouble never stops the recording
                log.exception("recording tap %r failed", tap)

    def _emit(self, topic: R.Topic, t_s: float, publish_ns: int, data: bytes) -> None:
        self._writer_write(topic.name, self._clock.to_ns(t_s), publish_ns, data)

    def _write_item(self, kind: str, publish_ns: int, payload: Any) -> None:
        if kind == "frame":
            self._write_frame(publish_ns, *payload)
        elif kind == "period":
            self._write_period(publish_ns, payload)
        else:
            self._emit(R.EVENTS, payload.t_s, publish_ns, payload.model_dump_json().encode())

    def _write_frame(self, publish_ns: int, rec: FrameRecord, message: bytes | None, jpeg: bytes | None,
                     image: np.ndarray | None) -> None:
        stamp_ns = self._clock.to_ns(rec.t_s)
        if not self.settings.images:  # boxes and verdicts only
            self._writer_write(R.FRAME.name, stamp_ns, publish_ns, rec.model_dump_json().encode())
            return
        if message is not None:
            jpeg = decode_video_message(message)[1]
        elif jpeg is None:
            assert image is not None
            ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            if not ok:
                raise ValueError(f"JPEG encoding of frame {rec.seq} failed")
            jpeg = buf.tobytes()
        stamp = {"sec": stamp_ns // 1_000_000_000, "nsec": stamp_ns % 1_000_000_000}
        image_msg = {"timestamp": stamp, "frame_id": CAMERA_FRAME, "format": "jpeg",
                     "data": base64.b64encode(jpeg).decode("ascii")}
        self._writer_write(R.IMAGE.name, stamp_ns, publish_ns, json.dumps(image_msg).encode())
        self._writer_write(R.CALIBRATION.name, stamp_ns, publish_ns, json.dumps(_calibration(rec, stamp)).encode())
        self._writer_write(R.ANNOTATIONS.name, stamp_ns, publish_ns,
                           json.dumps(_annotations(rec, stamp)).encode())
        self._writer_write(R.FRAME.name, stamp_ns, publish_ns, rec.model_dump_json().encode())

    def _write_period(self, publish_ns: int, p: PeriodItem) -> None:
        t = p.t_s
        if p.nav is not None:
            self._emit(R.NAV, t, publish_ns, _nav_record(p.nav).model_dump_json().encode())
            scan = p.nav.scan
            if scan is not None and scan.t_s != self._scan_t_s:  # each sweep once
                self._scan_t_s = scan.t_s
                self._emit(R.SCAN, scan.t_s, publish_ns, _laser_scan(scan, self._clock.to_ns(scan.t_s)))
        if p.setpoint is not None:
            sp = R.SetpointRecord(t_s=t, psi_rad=p.setpoint.psi_rad, u_m_s=p.setpoint.u_m_s,
                                  frame_t_s=p.frame_t_s)
            self._emit(R.SETPOINT, t, publish_ns, sp.model_dump_json().encode())
        if p.wrench is not None:
            wr = R.WrenchRecord(t_s=t, controller=p.controller, t1_n=p.wrench.t1_n, t2_n=p.wrench.t2_n)
            self._emit(R.WRENCH, t, publish_ns, wr.model_dump_json().encode())
        th = R.ThrustRecord(t_s=t, left_n=p.thrust.left_n, right_n=p.thrust.right_n, mode=p.mode,
                            reason=p.reason, saturated=p.saturated)
        self._emit(R.THRUST, t, publish_ns, th.model_dump_json().encode())
        if p.telemetry is not None:  # stamped after the world's step: its poses are of then
            tel = Telemetry.model_validate(p.telemetry)
            self._emit(R.TELEMETRY, tel.t_s, publish_ns, tel.model_dump_json().encode())
            if self._scene_due(tel.t_s):
                self._write_scene(tel.t_s, publish_ns, tel)

    def _scene_due(self, t_s: float) -> bool:
        due = self._scene_due_s
        if due is not None and due - SCENE_INTERVAL_S - RESET_JUMP_S <= t_s < due - 1e-6:
            return False
        if due is None or t_s < due - SCENE_INTERVAL_S - RESET_JUMP_S:  # the first, or a restarted clock
            due = t_s
        due += SCENE_INTERVAL_S
        self._scene_due_s = due if t_s < due else t_s + SCENE_INTERVAL_S  # a late sample: from here on
        return True

    def _write_scene(self, t_s: float, publish_ns: int, tel: Telemetry) -> None:
        """The boats' poses as frames (``/tf``: world -> usv, world -> target) and boxes (``/scene``)."""
        ns = self._clock.to_ns(t_s)
        stamp = {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
        poses = {name: pose for name, pose in (("usv", tel.usv), ("target", tel.target)) if pose is not None}
        if not poses:
            return
        transforms = [{"timestamp": stamp, "parent_frame_id": "world", "child_frame_id": name,
                       "translation": {"x": p.x_m, "y": p.y_m, "z": 0.0},
                       "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(p.psi_rad / 2), "w": math.cos(p.psi_rad / 2)}}
                      for name, p in poses.items()]
        if "usv" in poses:  # the camera on the mast, so the 3D panel can place the image
            transforms.append({"timestamp": stamp, "parent_frame_id": "usv", "child_frame_id": CAMERA_FRAME,
                               "translation": {"x": 0.0, "y": 0.0, "z": self.camera_height_m},
                               "rotation": _OPTICAL_IN_BODY})
        self._writer_write(R.TF.name, ns, publish_ns, json.dumps({"transforms": transforms}).encode())
        entities = [_boat_entity(name, stamp) for name in poses]
        self._writer_write(R.SCENE.name, ns, publish_ns, json.dumps({"deletions": [], "entities": entities}).encode())
        self._write_map(ns, publish_ns, stamp, tel)

    def _write_map(self, ns: int, publish_ns: int, stamp: dict[str, int], tel: Telemetry) -> None:
        """Own ship and the target's estimate on the globe (``/map/*``, Foxglove's Map panel)."""
        datum = self._datum
        usv = tel.usv_latlon_deg or (local_enu_to_latlon(tel.usv.x_m, tel.usv.y_m, *datum)
                                     if tel.usv is not None and datum is not None else None)
        if usv is not None:
            self._writer_write(R.MAP_USV.name, ns, publish_ns, json.dumps(location_fix(stamp, "usv", usv)).encode())
        est = tel.target_estimate_m
        if est is not None and datum is not None:
            fix = location_fix(stamp, "target", local_enu_to_latlon(*est, *datum), tel.target_uncertainty)
            self._writer_write(R.MAP_TARGET.name, ns, publish_ns, json.dumps(fix).encode())

    def _poll(self) -> None:
        now_ns = time.time_ns()
        if self._events is not None:
            for t_s, text in self._new_events(self._events()):
                rec = EventRecord(t_s=t_s, source="supervisor", text=text)
                self._emit(R.EVENTS, t_s, now_ns, rec.model_dump_json().encode())
        if self._status is not None and time.monotonic() >= self._status_due_s:
            self._status_due_s = time.monotonic() + self.settings.status_interval_s
            status = Status.model_validate(self._status())
            self._emit(R.STATUS, status.t_s, now_ns, status.model_dump_json().encode())
            self._write_areas(status, now_ns)

    def _write_areas(self, status: Status, now_ns: int) -> None:
        """The keep-in area and the autopilot's fence (``/map/areas``) when they change, and every
        ``AREAS_EVERY_S`` (so each rotated file has them)."""
        chart = status.chart
        self._datum = chart.datum_latlon_deg if chart is not None else None
        text = areas_geojson(status.keep_in, chart.fence if chart is not None else None, self._datum)
        last = self._areas
        if last is not None and last[0] == text and status.t_s - last[1] < AREAS_EVERY_S and status.t_s >= last[1]:
            return
        self._areas = (text, status.t_s)
        self._emit(R.MAP_AREAS, status.t_s, now_ns, json.dumps({"geojson": text}).encode())

    def _new_events(self, events: list[tuple[float, str]]) -> list[tuple[float, str]]:
        last = self._last_event
        if not events:
            return []
        if last is None:
            new = events
        elif last in events:
            idx = len(events) - 1 - events[::-1].index(last)
            new = events[idx + 1:]
        else:  # the log rolled over (or the world restarted): all that is not older
            new = [e for e in events if e[0] >= last[0]] or events
        self._last_event = events[-1]
        return new

    def _write_stats(self) -> None:
        """A closing metadata record: what the loop offered and what was dropped."""
        s = self.stats()
        if self._writer.path is None:
            return
        # written into the last file before it is finished (see RotatingWriter.close)
        self._writer.annotate("usvdash.stats", {"offered": json.dumps(s.offered),
                                                "dropped": json.dumps(s.dropped),
                                                "counts": json.dumps(self.counts)})


def _box_points(box: list[float]) -> list[dict[str, float]]:
    x, y, w, h = box
    return [{"x": x, "y": y}, {"x": x + w, "y": y}, {"x": x + w, "y": y + h}, {"x": x, "y": y + h}]


def _annotations(rec: FrameRecord, stamp: dict[str, int]) -> dict[str, Any]:
    points, texts = [], []
    if rec.box is not None:
        r, g, b, a = _COLORS.get(rec.track_state, _COLORS["none"])
        color = {"r": r, "g": g, "b": b, "a": a}
        points.append({"timestamp": stamp, "type": LINE_LOOP, "points": _box_points(rec.box),
                       "outline_color": color, "outline_colors": [], "fill_color": {"r": 0, "g": 0, "b": 0, "a": 0},
                       "thickness": 2.0})
        score = "" if rec.score is None else f" {rec.score:.2f}"
        texts.append({"timestamp": stamp, "position": {"x": rec.box[0], "y": max(0.0, rec.box[1] - 4)},
                      "text": f"{rec.tracker} {rec.track_state}{score}", "font_size": 14.0,
                      "text_color": color, "background_color": {"r": 0, "g": 0, "b": 0, "a": 0.5}})
    if rec.truth_box is not None:
        points.append({"timestamp": stamp, "type": LINE_LOOP, "points": _box_points(rec.truth_box),
                       "outline_color": {"r": 0.2, "g": 0.5, "b": 1.0, "a": 0.8}, "outline_colors": [],
                       "fill_color": {"r": 0, "g": 0, "b": 0, "a": 0}, "thickness": 1.0})
    return {"circles": [], "points": points, "texts": texts}


_BOAT_COLORS = {"usv": {"r": 1.0, "g": 0.6, "b": 0.1, "a": 1.0}, "target": {"r": 0.9, "g": 0.9, "b": 0.9, "a": 1.0}}


def _boat_entity(name: str, stamp: dict[str, int]) -> dict[str, Any]:
    """A boat as a ``foxglove.SceneEntity``: one cube in its own frame (every list the schema requires)."""
    cube = {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.2},
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "size": {"x": 1.5 if name == "usv" else 2.0, "y": 0.8, "z": 0.4}, "color": _BOAT_COLORS[name]}
    return {"timestamp": stamp, "frame_id": name, "id": name, "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": True, "metadata": [{"key": "role", "value": name}],
            "arrows": [], "cubes": [cube], "spheres": [], "cylinders": [], "lines": [], "triangles": [],
            "texts": [], "models": []}


def _calibration(rec: FrameRecord, stamp: dict[str, int]) -> dict[str, Any]:
    """The frame's pinhole intrinsics as ``foxglove.CameraCalibration`` (no distortion: ``plumb_bob``, D = 0)."""
    fx, fy, cx, cy = rec.fx_px, rec.fy_px, rec.cx_px, rec.cy_px
    return {"timestamp": stamp, "frame_id": CAMERA_FRAME, "width": rec.width, "height": rec.height,
            "distortion_model": "plumb_bob", "D": [0.0] * 5,
            "K": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "P": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]}


def _laser_scan(scan: LaserScan, stamp_ns: int) -> bytes:
    """A sweep as ``foxglove.LaserScan`` in the USV's frame; a beam with no return has range
    ``NO_RETURN_M`` (see there) and intensity 0, a return intensity 1, so a panel can colour by intensity."""
    ok = scan.valid()
    ranges = np.where(ok, np.asarray(scan.ranges_m, dtype=np.float64), NO_RETURN_M)
    msg = {"timestamp": {"sec": stamp_ns // 1_000_000_000, "nsec": stamp_ns % 1_000_000_000},
           "frame_id": "usv",
           "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.3},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
           "start_angle": scan.angle_min_rad,
           "end_angle": scan.angle_min_rad + scan.angle_step_rad * max(0, scan.n_beams - 1),
           "ranges": [round(float(r), 3) if hit else NO_RETURN_M for r, hit in zip(ranges, ok, strict=True)],
           "intensities": ok.astype(np.float64).tolist()}
    return json.dumps(msg).encode()


def _nav_record(nav: NavState) -> R.NavRecord:
    return R.NavRecord(
        t_s=nav.t_s, psi_rad=nav.psi_rad, r_rad_s=nav.r_rad_s, roll_rad=nav.roll_rad,
        pitch_rad=nav.pitch_rad, u_m_s=nav.u_m_s, sog_m_s=nav.sog_m_s, x_m=nav.x_m, y_m=nav.y_m,
        range_m=nav.range_m, range_bearing_rad=nav.range_bearing_rad,
        obstacles=[list(o) for o in nav.obstacles], ages_s=dict(nav.ages_s), fault=nav.fault)
