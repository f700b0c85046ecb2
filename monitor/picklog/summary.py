"""Write the summary section of an MCAP file from scanned records (the repair's second half).

Mirrors ``mcap.writer.Writer.finish``: DataEnd, then schemas, channels, statistics, chunk indexes,
attachment and metadata indexes, summary offsets, the footer with its CRC, and the magic.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Sequence
from typing import BinaryIO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    AttachmentIndex,
    ChunkIndex,
    DataEnd,
    Footer,
    McapRecord,
    MessageIndex,
    MetadataIndex,
    Statistics,
    SummaryOffset,
)

from monitor.picklog.scan import MAGIC, ScannedChunk, ScanResult

__all__ = ["message_indexes", "write_summary"]


def message_indexes(chunk: ScannedChunk) -> list[MessageIndex]:
    """The message index records of ``chunk``, rebuilt from its messages (one per channel)."""
    by_channel: dict[int, list[tuple[int, int]]] = defaultdict(list)
    for offset, msg in chunk.messages:
        by_channel[msg.channel_id].append((msg.log_time, offset))
    return [MessageIndex(cid, sorted(entries)) for cid, entries in sorted(by_channel.items())]


def _statistics(scan: ScanResult, chunks: Sequence[ScannedChunk]) -> Statistics:
    counts: dict[int, int] = defaultdict(int)
    times: list[int] = []
    for c in chunks:
        for _, m in c.messages:
            counts[m.channel_id] += 1
            times.append(m.log_time)
    return Statistics(
        attachment_count=len(scan.attachments),
        channel_count=len(scan.channels),
        channel_message_counts=dict(sorted(counts.items())),
        chunk_count=len(chunks),
        message_count=sum(counts.values()),
        message_end_time=max(times, default=0),
        message_start_time=min(times, default=0),
        metadata_count=len(scan.metadata),
        schema_count=len(scan.schemas),
    )


def write_summary(
    out: BinaryIO, data_end_offset: int, scan: ScanResult, chunks: Sequence[ScannedChunk]
) -> None:
    """Write DataEnd at ``data_end_offset`` (= ``out.tell()``) and a complete summary after it."""
    b = RecordBuilder()
    DataEnd(0).write(b)  # 0: data-section CRC not computed
    head = b.end()  # type: ignore[no-untyped-call]
    out.write(head)
    summary_start = data_end_offset + len(head)

    s = RecordBuilder()
    offsets: list[SummaryOffset] = []

    def group(opcode: Opcode, records: Sequence[McapRecord]) -> None:
        start = s.count
        for r in records:
            r.write(s)
        offsets.append(SummaryOffset(opcode, summary_start + start, s.count - start))

    group(Opcode.SCHEMA, list(scan.schemas.values()))
    group(Opcode.CHANNEL, list(scan.channels.values()))
    group(Opcode.STATISTICS, [_statistics(scan, chunks)])
    group(
        Opcode.CHUNK_INDEX,
        [
            ChunkIndex(
                chunk_length=c.length,
                chunk_start_offset=c.offset,
                compression=c.chunk.compression,
                compressed_size=len(c.chunk.data),
                message_end_time=c.chunk.message_end_time,
                message_index_length=c.index_end - (c.offset + c.length),
                message_index_offsets=dict(sorted(c.index_offsets.items())),
                message_start_time=c.chunk.message_start_time,
                uncompressed_size=c.chunk.uncompressed_size,
            )
            for c in chunks
        ],
    )
    group(
        Opcode.ATTACHMENT_INDEX,
        [
            AttachmentIndex(
                offset=off,
                length=length,
                create_time=a.create_time,
                log_time=a.log_time,
                data_size=len(a.data),
                name=a.name,
                media_type=a.media_type,
            )
            for off, length, a in scan.attachments
        ],
    )
    group(
        Opcode.METADATA_INDEX,
        [
            MetadataIndex(offset=off, length=length, name=md.name)
            for off, length, md in scan.metadata
        ],
    )
    summary_offset_start = summary_start + s.count
    for o in offsets:
        o.write(s)
    summary = s.end()  # type: ignore[no-untyped-call]
    crc = zlib.crc32(summary)
    crc = zlib.crc32(
        struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc
    )
    out.write(summary)
    f = RecordBuilder()
    Footer(
        summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc
    ).write(f)
    out.write(f.end())  # type: ignore[no-untyped-call]
    out.write(MAGIC)
