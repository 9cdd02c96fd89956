"""Frames from the loop process to the API process through shared memory; the newest frame wins.

A ``FrameRing`` is one ``multiprocessing.shared_memory`` segment of ``SLOTS`` slots. The loop
writes frame ``seq`` into slot ``seq % SLOTS`` (the video message, JPEG plus metadata, and, when
asked, the raw BGR image for the H.264 encoder) and sends a ``FrameOut`` notice; the API reads
the slot when the notice arrives. Nothing waits on anybody: a reader that falls ``SLOTS`` frames
behind finds its slot overwritten, sees it by the slot's sequence numbers (written before and
after the data, checked after the copy, a seqlock) and skips that frame. A frame larger than the
segment's slots gets a new, larger segment (a new name in the notice); the loop unlinks its
segments when it stops, the API side those of a loop that was killed.
"""

from __future__ import annotations

import contextlib
import os
import struct
from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np

SLOTS = 4
HEADER = struct.Struct("<QQIIII")  # seq before, seq after, message bytes, height, width, channels
_SEQ_AFTER_AT = 8


@dataclass(frozen=True)
class RingFrame:
    seq: int
    message: bytes
    image_bgr: np.ndarray | None


def _buf(shm: shared_memory.SharedMemory) -> memoryview:
    buf = shm.buf
    assert buf is not None, "the segment is closed"
    return buf


def _slot_bytes(message_max: int, image_max: int) -> int:
    return HEADER.size + message_max + image_max


def _attach(name: str) -> shared_memory.SharedMemory:
    """Attach to a segment the loop made. Python 3.11 registers it with the resource tracker that
    the loop process shares with us (spawn passes it on), so whichever side unlinks it first also
    takes it off the tracker's list, and nothing is reported leaked."""
    return shared_memory.SharedMemory(name=name)


SHM_DIR = "/dev/shm"
"""Where Linux keeps POSIX shared memory (elsewhere: no sweep)."""


def remove_stale(prefix: str = "usvdash") -> list[str]:
    """Unlink ``{prefix}-{pid}-...`` segments whose server process is gone: left by a server and
    its loop both killed at once (SIGKILL, the OOM killer) before either could unlink them."""
    removed: list[str] = []
    with contextlib.suppress(OSError):
        for name in os.listdir(SHM_DIR):
            parts = name.split("-")
            if len(parts) < 3 or parts[0] != prefix or not parts[1].isdigit():
                continue
            try:
                os.kill(int(parts[1]), 0)
            except ProcessLookupError:
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(SHM_DIR, name))
                    removed.append(name)
            except PermissionError:  # alive, someone else's
                pass
    return removed


class FrameWriter:
    """The loop's side: segments named ``{prefix}-{n}``, grown when a frame does not fit."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self._shm: shared_memory.SharedMemory | None = None
        self._made: list[shared_memory.SharedMemory] = []
        self._message_max = 0
        self._image_max = 0

    def write(self, seq: int, message: bytes, image_bgr: np.ndarray | None) -> tuple[str, int]:
        """Store frame ``seq``; returns (segment name, slot) for the notice."""
        image = np.ascontiguousarray(image_bgr, dtype=np.uint8) if image_bgr is not None else None
        image_n = image.nbytes if image is not None else 0
        if self._shm is None or len(message) > self._message_max or image_n > self._image_max:
            self._grow(len(message), image_n)
        shm = self._shm
        assert shm is not None
        slot = seq % SLOTS
        base = slot * _slot_bytes(self._message_max, self._image_max)
        buf = _buf(shm)
        h, w, c = (image.shape + (1,))[:3] if image is not None else (0, 0, 0)
        struct.pack_into("<Q", buf, base, seq)  # seq before: a reader copying now sees a torn slot
        body = base + HEADER.size
        buf[body:body + len(message)] = message
        if image is not None:
            start = body + self._message_max
            buf[start:start + image_n] = image.reshape(-1).data
        struct.pack_into("<IIII", buf, base + 16, len(message), h, w, c)
        struct.pack_into("<Q", buf, base + _SEQ_AFTER_AT, seq)
        return shm.name, slot

    def _grow(self, message_n: int, image_n: int) -> None:
        self._message_max = max(2 * message_n, self._message_max, 1 << 16)
        self._image_max = max(image_n, self._image_max)
        size = 8 + SLOTS * _slot_bytes(self._message_max, self._image_max)
        shm = shared_memory.SharedMemory(name=f"{self.prefix}-{len(self._made)}", create=True, size=size)
        struct.pack_into("<II", _buf(shm), size - 8, self._message_max, self._image_max)
        self._made.append(shm)
        self._shm = shm

    def close(self) -> None:
        for shm in self._made:
            with contextlib.suppress(Exception):
                shm.close()
            with contextlib.suppress(FileNotFoundError):
                shm.unlink()
        self._made.clear()
        self._shm = None


class FrameReader:
    """The API's side: attaches to each segment named in a notice, copies a slot out."""

    def __init__(self) -> None:
        self._segments: dict[str, tuple[shared_memory.SharedMemory, int, int]] = {}
        self.torn = 0
        """Frames skipped because the loop had overwritten their slot before the copy ended."""

    def read(self, name: str, slot: int, seq: int) -> RingFrame | None:
        """The frame ``seq`` from ``slot`` of segment ``name``; None if it was overwritten."""
        shm, message_max, image_max = self._segment(name)
        base = slot * _slot_bytes(message_max, image_max)
        buf = _buf(shm)
        _, after, n, h, w, c = HEADER.unpack_from(buf, base)
        if after != seq:
            self.torn += 1
            return None
        body = base + HEADER.size
        message = bytes(buf[body:body + n])
        image = None
        if h:
            start = body + message_max
            flat = np.frombuffer(buf, np.uint8, h * w * c, start).copy()
            image = flat.reshape((h, w, c) if c > 1 else (h, w))
        (before,) = struct.unpack_from("<Q", buf, base)
        if before != seq:
            self.torn += 1
            return None
        return RingFrame(seq, message, image)

    def _segment(self, name: str) -> tuple[shared_memory.SharedMemory, int, int]:
        got = self._segments.get(name)
        if got is None:
            shm = _attach(name)
            message_max, image_max = struct.unpack_from("<II", _buf(shm), shm.size - 8)
            got = self._segments[name] = (shm, message_max, image_max)
        return got

    def close(self, *, unlink: bool = False) -> None:
        """Detach; with ``unlink`` also remove the segments (a loop that was killed left them)."""
        for shm, _, _ in self._segments.values():
            with contextlib.suppress(Exception):
                shm.close()
            if unlink:
                with contextlib.suppress(FileNotFoundError):
                    shm.unlink()
        self._segments.clear()
