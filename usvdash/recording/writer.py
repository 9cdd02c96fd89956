"""MCAP files on disk: chunked, flushed often, rotated by size and age, old ones deleted.

One ``RotatingWriter`` belongs to the recorder's thread (it is not locked). Every file is a
complete MCAP once closed; while it is written, a chunk is closed and flushed at least every
``flush_interval_s``, so a process killed with SIGKILL leaves a file whose chunks up to the last
flush read back (``usvdash.recording.reader`` stops at the torn tail).
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO

from mcap.writer import CompressionType, Writer

from usvdash.recording.records import Topic
from usvdash.recording.schemas import schema_bytes

log = logging.getLogger(__name__)

PROFILE = ""  # plain JSON-schema'd messages: no ROS profile
CHUNK_BYTES = 1 << 20


class RotatingWriter:
    """Writes messages to ``folder/<prefix>-<UTC time>-<n>.mcap``, one file at a time.

    Args:
        folder: created if missing.
        prefix: the start of every file name (e.g. ``usvdash-serve``).
        topics: the channels every file declares.
        max_file_bytes: rotate once a file is this big.
        max_file_s: rotate once a file is this old (wall clock).
        max_total_bytes: delete the oldest ``*.mcap`` in ``folder`` beyond this total.
        max_files: and beyond this count.
        flush_interval_s: the longest time a message waits in memory before it reaches the file.
        metadata: written as an MCAP metadata record ``usvdash`` in every file.
        clock: monotonic seconds (tests).
    """

    def __init__(
        self,
        folder: Path,
        prefix: str,
        topics: Sequence[Topic],
        *,
        max_file_bytes: int,
        max_file_s: float,
        max_total_bytes: int,
        max_files: int,
        flush_interval_s: float,
        metadata: dict[str, str] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.folder = Path(folder)  # created with the first file
        self.prefix = prefix
        self.topics = tuple(topics)
        self.max_file_bytes, self.max_file_s = max_file_bytes, max_file_s
        self.max_total_bytes, self.max_files = max_total_bytes, max_files
        self.flush_interval_s = flush_interval_s
        self.metadata = dict(metadata or {})
        self._clock = clock
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._opened_s = 0.0
        self._flushed_s = 0.0
        self._pending = 0
        self._index = 0
        self.path: Path | None = None
        self.files: list[Path] = []
        self.counts: Counter[str] = Counter()
        self.messages = 0
        self.bytes_written = 0
        self.deleted: list[Path] = []

    # ------------------------------------------------------------------ writing
    def write(self, topic: str, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        """Add one message; opens or rotates the file as needed."""
        if self._writer is None or self._due_rotation():
            self._rotate()
        assert self._writer is not None
        self._writer.add_message(self._channels[topic], log_time_ns, data, publish_time_ns)
        self.counts[topic] += 1
        self.messages += 1
        self._pending += 1

    def tick(self) -> None:
        """Flush when the last flush is ``flush_interval_s`` old (call often)."""
        if self._writer is not None and self._pending and \
                self._clock() - self._flushed_s >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress and push the bytes to the operating system."""
        if self._writer is None or self._stream is None:
            return
        self._writer.flush()
        self._flushed_s = self._clock()
        self._pending = 0

    def annotate(self, name: str, data: dict[str, str]) -> None:
        """Add a metadata record to the current file (none open: nothing)."""
        if self._writer is not None:
            self._writer.add_metadata(name, data)

    def close(self) -> None:
        """Finish the current file (summary, indexes), then apply the retention limits."""
        self._finish()
        self._retain()

    # ------------------------------------------------------------------ files
    def _due_rotation(self) -> bool:
        assert self._stream is not None
        return (self._stream.tell() >= self.max_file_bytes
                or self._clock() - self._opened_s >= self.max_file_s)

    def _rotate(self) -> None:
        self._finish()
        self._retain()
        self.folder.mkdir(parents=True, exist_ok=True)
        self._index += 1
        stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
        path = self.folder / f"{self.prefix}-{stamp}-{self._index:03d}.mcap"
        self._stream = open(path, "wb")  # noqa: SIM115 - closed in _finish
        writer = Writer(self._stream, chunk_size=CHUNK_BYTES, compression=CompressionType.LZ4)
        writer.start(profile=PROFILE, library="usvdash")
        writer.add_metadata("usvdash", {**self.metadata, "file_index": str(self._index)})
        self._channels = {}
        for topic in self.topics:
            schema_id = writer.register_schema(topic.schema_name, "jsonschema", schema_bytes(topic.schema))
            self._channels[topic.name] = writer.register_channel(topic.name, "json", schema_id)
        writer.flush()
        self._writer, self.path = writer, path
        self._opened_s = self._flushed_s = self._clock()
        self.files.append(path)
        log.info("recording to %s", path)

    def _finish(self) -> None:
        if self._writer is None or self._stream is None:
            return
        try:
            self._writer.finish()
            self.bytes_written += self._stream.tell()
        finally:
            self._stream.close()
            self._writer, self._stream = None, None

    def _retain(self) -> None:
        """Delete the oldest closed recordings beyond ``max_files`` or ``max_total_bytes``."""
        current = self.path if self._writer is not None else None
        files = sorted(self.folder.glob("*.mcap"), key=lambda p: (p.stat().st_mtime, p.name))
        total = sum(p.stat().st_size for p in files)
        for old in list(files):
            if len(files) <= self.max_files and total <= self.max_total_bytes:
                break
            if old == current:
                continue
            size = old.stat().st_size
            old.unlink(missing_ok=True)
            files.remove(old)
            total -= size
            self.deleted.append(old)
            log.info("recording retention: deleted %s", old)

    @property
    def current_bytes(self) -> int:
        return self._stream.tell() if self._stream is not None else 0


def metadata_for(kind: str, settings_json: str) -> dict[str, str]:
    """The ``usvdash`` metadata record: what ran, when, with which settings."""
    return {"kind": kind, "started_utc": dt.datetime.now(dt.UTC).isoformat(),
            "settings": settings_json, "format": json.dumps({"version": 1})}
