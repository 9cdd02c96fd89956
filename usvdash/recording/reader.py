"""Reading a recording back, also one whose writer was killed (a torn last chunk is dropped).

``iter_messages(path)`` walks the records in file order with the ``mcap`` library's stream reader
and stops quietly at a truncated tail; ``open_recording(path)`` loads a file into a ``Recording``:
frames (JPEG bytes + ``FrameRecord``), navigation and the other topics, on one timeline in seconds
from the first message (from the MCAP log times, so it stays increasing when the simulator restarted).
"""

from __future__ import annotations

import base64
import bisect
import json
import logging
import struct
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Metadata
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader

from usvdash.errors import ConfigError
from usvdash.recording import records as R
from usvdash.recording.records import FrameRecord, NavRecord

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Message:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def json(self) -> Any:
        return json.loads(self.data)


@dataclass
class ReadResult:
    """Set while iterating: whether the file ended cleanly, and its metadata records."""

    complete: bool = False
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def iter_messages(path: Path | str, topics: Iterable[str] | None = None,
                  result: ReadResult | None = None) -> Iterator[Message]:
    """Every message of ``path`` in file order; a torn tail ends the iteration without an error.

    Raises:
        ConfigError: ``path`` is missing or is not an MCAP file.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"recording '{p}' not found")
    wanted = set(topics) if topics is not None else None
    result = result if result is not None else ReadResult()
    channels: dict[int, str] = {}
    with open(p, "rb") as f:
        reader = StreamReader(f, record_size_limit=1 << 30)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                result.complete = True
                return
            except McapError as exc:
                if not channels:
                    raise ConfigError(f"recording '{p}' is not a readable MCAP file: {exc}") from None
                log.info("recording %s ends in a torn record (%s): read up to there", p, exc)
                return
            except (struct.error, ValueError, EOFError, RuntimeError) as exc:  # a torn, compressed chunk
                log.info("recording %s ends in a damaged chunk (%s): read up to there", p, exc)
                return
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, McapMessage):
                topic = channels.get(record.channel_id, "")
                if wanted is None or topic in wanted:
                    yield Message(topic, record.log_time, record.publish_time, record.data)
            elif isinstance(record, Metadata):
                result.metadata[record.name] = dict(record.metadata)


@dataclass(frozen=True)
class RecordedFrame:
    """One frame: ``t_s`` on the recording's timeline, the loop's record, the JPEG."""

    t_s: float
    record: FrameRecord
    jpeg: bytes

    def image(self) -> np.ndarray:
        img = cv2.imdecode(np.frombuffer(self.jpeg, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError(f"frame {self.record.seq}: the JPEG does not decode")
        return img


@dataclass
class Recording:
    """A recording in memory (the JPEGs as they are; decoded only when asked)."""

    path: Path
    start_ns: int
    frames: list[RecordedFrame]
    nav: list[tuple[float, NavRecord]]
    series: dict[str, list[tuple[float, Any]]]
    """Every other usvdash topic: ``(t_s, decoded JSON)`` in order."""
    counts: Counter[str]
    complete: bool
    metadata: dict[str, dict[str, str]]

    @property
    def duration_s(self) -> float:
        ends = [self.frames[-1].t_s] if self.frames else []
        ends += [v[-1][0] for v in self.series.values() if v]
        return max(ends, default=0.0)

    @property
    def settings_json(self) -> str | None:
        return self.metadata.get("usvdash", {}).get("settings")

    def nav_sample_at(self, t_s: float) -> tuple[float, NavRecord] | None:
        """The newest navigation record at or before ``t_s``, with its time on the timeline."""
        i = bisect.bisect_right(self._nav_times, t_s + 1e-9) - 1
        return self.nav[i] if i >= 0 else None

    def scan_at(self, t_s: float) -> tuple[float, dict[str, Any]] | None:
        """The newest LiDAR sweep (``foxglove.LaserScan`` JSON) at or before ``t_s``, with its time."""
        sweeps = self.series.get(R.SCAN.name, [])
        i = bisect.bisect_right(self._scan_times, t_s + 1e-9) - 1
        return sweeps[i] if i >= 0 else None

    def frame_index_at(self, t_s: float) -> int:
        """Index of the newest frame at or before ``t_s`` (-1: none yet)."""
        return bisect.bisect_right(self._frame_times, t_s) - 1

    def __post_init__(self) -> None:
        self._nav_times = [t for t, _ in self.nav]
        self._frame_times = [f.t_s for f in self.frames]
        self._scan_times = [t for t, _ in self.series.get(R.SCAN.name, [])]


def open_recording(path: Path | str) -> Recording:
    """Load ``path`` (complete or cut short).

    Raises:
        ConfigError: missing, not MCAP, or holding no usvdash topics.
    """
    result = ReadResult()
    start_ns: int | None = None
    images: dict[int, bytes] = {}
    frames: list[RecordedFrame] = []
    nav: list[tuple[float, NavRecord]] = []
    series: dict[str, list[tuple[float, Any]]] = {}
    counts: Counter[str] = Counter()
    for msg in iter_messages(path, result=result):
        counts[msg.topic] += 1
        if start_ns is None:
            start_ns = msg.log_time_ns
        t_s = (msg.log_time_ns - start_ns) / 1e9
        if msg.topic == R.IMAGE.name:
            images[msg.log_time_ns] = base64.b64decode(msg.json()["data"])
        elif msg.topic == R.FRAME.name:
            jpeg = images.pop(msg.log_time_ns, None)
            if jpeg is not None:
                frames.append(RecordedFrame(t_s, FrameRecord.model_validate_json(msg.data), jpeg))
        elif msg.topic == R.NAV.name:
            nav.append((t_s, NavRecord.model_validate_json(msg.data)))
        elif msg.topic != R.ANNOTATIONS.name:
            series.setdefault(msg.topic, []).append((t_s, msg.json()))
    if start_ns is None:
        raise ConfigError(f"recording '{path}' holds no messages")
    frames.sort(key=lambda f: f.t_s)
    nav.sort(key=lambda n: n[0])
    return Recording(Path(path), start_ns, frames, nav, series, counts, result.complete, result.metadata)
