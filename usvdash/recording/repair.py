"""A recording cut short (SIGKILL, power loss) made whole again.

A killed ``serve`` leaves a file whose chunks up to the last flush read back, but with no summary
and no footer, which Lichtblick and some Foxglove versions refuse to open. This reads the file with
the ``mcap`` library's stream reader up to its torn tail and writes every schema, channel, message,
metadata record and attachment again with the library's ``Writer``, which adds the chunk indexes,
the summary (statistics) and the footer (``usvdash repair IN OUT``; IN is never changed).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from usvdash.errors import ConfigError
from usvdash.recording.writer import CHUNK_BYTES

log = logging.getLogger(__name__)


@dataclass
class RepairResult:
    """What was copied, and whether the input ended cleanly (then nothing needed repair)."""

    messages: int = 0
    channels: int = 0
    metadata: int = 0
    attachments: int = 0
    complete: bool = False
    torn: str | None = None
    """Why reading stopped early (the torn record), or None."""
    counts: dict[str, int] = field(default_factory=dict)


def repair(src: Path, dst: Path) -> RepairResult:
    """Copy ``src`` to ``dst`` up to its last whole record, with summary and footer.

    Raises:
        ConfigError: ``src`` is missing or no MCAP file, or ``dst`` is ``src``.
    """
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise ConfigError(f"recording '{src}' not found")
    if dst.exists() and dst.resolve() == src.resolve():
        raise ConfigError(f"repair writes a new file: OUT must not be IN ('{src}')")
    result = RepairResult()
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    topics: dict[int, str] = {}
    with open(src, "rb") as f_in:
        records = StreamReader(f_in, record_size_limit=1 << 30).records
        try:
            first = next(records)
        except (McapError, StopIteration) as exc:
            raise ConfigError(f"recording '{src}' is not an MCAP file: {exc}") from None
        if not isinstance(first, Header):
            raise ConfigError(f"recording '{src}' does not start with an MCAP header")
        dst.parent.mkdir(parents=True, exist_ok=True)
        with open(dst, "wb") as f_out:
            writer = Writer(f_out, chunk_size=CHUNK_BYTES, compression=CompressionType.LZ4)
            writer.start(profile=first.profile, library=first.library or "usvdash")
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    result.complete = True
                    break
                except McapError as exc:  # the torn tail
                    result.torn = f"{type(exc).__name__} {exc}".strip()
                    break
                if isinstance(record, Schema) and record.id not in schemas:
                    schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = writer.register_channel(
                        record.topic, record.message_encoding, schemas.get(record.schema_id, 0), record.metadata)
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    writer.add_message(channels[record.channel_id], record.log_time, record.data,
                                       record.publish_time, record.sequence)
                    topic = topics[record.channel_id]
                    result.counts[topic] = result.counts.get(topic, 0) + 1
                    result.messages += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, record.metadata)
                    result.metadata += 1
                elif isinstance(record, Attachment):
                    writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type,
                                          record.data)
                    result.attachments += 1
            writer.finish()
    result.channels = len(channels)
    return result

