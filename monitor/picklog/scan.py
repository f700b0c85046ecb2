"""A record-level scan of an MCAP file that tolerates a torn tail (for repair and verify).

Reads records front to back with their byte offsets, checks each chunk's CRC and contents, and
stops at the first record that is incomplete or garbled. What it returns is enough to rebuild a
summary: schemas, channels, per-chunk message indexes, attachment and metadata indexes.
"""

from __future__ import annotations

import io
import mmap
import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)
from mcap.stream_reader import CRCValidationError, get_chunk_data_stream

__all__ = ["MAGIC", "ScanResult", "ScannedChunk", "scan_file"]

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = 9  # opcode (1) + length (8)
_KNOWN = {int(op) for op in Opcode}


@dataclass
class ScannedChunk:
    offset: int  # of the chunk record
    length: int  # of the chunk record, header included
    chunk: Chunk
    messages: list[tuple[int, Message]]  # (offset inside the uncompressed records, message)
    index_end: int  # end of the message index records that follow (== offset + length if none)
    index_offsets: dict[int, int] = field(default_factory=dict)  # channel -> MessageIndex offset

    @property
    def channels(self) -> set[int]:
        return {m.channel_id for _, m in self.messages}

    @property
    def indexes_complete(self) -> bool:
        return set(self.index_offsets) == self.channels


@dataclass
class ScanResult:
    size: int
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[ScannedChunk] = field(default_factory=list)
    attachments: list[tuple[int, int, Attachment]] = field(default_factory=list)
    metadata: list[tuple[int, int, Metadata]] = field(default_factory=list)
    data_end_offset: int | None = None  # where the DataEnd record starts
    good_end: int = 0  # end of the last complete record of the data section
    problem: str | None = None  # why the scan stopped early (None: clean)
    problem_offset: int | None = None
    footer: Footer | None = None
    trailing_magic: bool = False

    @property
    def finished(self) -> bool:
        return self.footer is not None and self.trailing_magic


def _parse_chunk(chunk: Chunk) -> tuple[list[tuple[int, Message]], list[Schema], list[Channel]]:
    """Messages (with their offsets in the uncompressed records), schemas and channels of a
    chunk; raises ValueError for a CRC mismatch or a record that runs past the chunk."""
    try:
        stream, _ = get_chunk_data_stream(chunk, validate_crc=True)
    except CRCValidationError as exc:
        raise ValueError("chunk CRC mismatch") from exc
    data = stream.read(chunk.uncompressed_size)
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk holds {len(data)} bytes, header says {chunk.uncompressed_size}")
    messages: list[tuple[int, Message]] = []
    schemas: list[Schema] = []
    channels: list[Channel] = []
    pos = 0
    while pos < len(data):
        if pos + _RECORD_HEAD > len(data):
            raise ValueError("record header runs past the end of its chunk")
        opcode, length = struct.unpack_from("<BQ", data, pos)
        body = data[pos + _RECORD_HEAD : pos + _RECORD_HEAD + length]
        if len(body) != length:
            raise ValueError("record runs past the end of its chunk")
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.MESSAGE:
            messages.append((pos, Message.read(stream, length)))
        elif opcode == Opcode.SCHEMA:
            schemas.append(Schema.read(stream))
        elif opcode == Opcode.CHANNEL:
            channels.append(Channel.read(stream))
        pos += _RECORD_HEAD + length
    return messages, schemas, channels


def scan_file(path: Path) -> ScanResult:
    """Scan ``path``; never raises for bad content (see ``problem``), only for OS errors."""
    with open(path, "rb") as f:
        size = f.seek(0, io.SEEK_END)
        if size == 0:
            return ScanResult(size=0, problem="empty file", problem_offset=0)
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
            return _scan(m, size)


def _scan(m: mmap.mmap, size: int) -> ScanResult:
    res = ScanResult(size=size)
    if size < len(MAGIC) or m[: len(MAGIC)] != MAGIC:
        res.problem, res.problem_offset = "not an MCAP file (bad leading magic)", 0
        return res
    pos = len(MAGIC)
    res.good_end = pos
    last_chunk: ScannedChunk | None = None
    while True:
        if pos == size:
            break
        if pos + _RECORD_HEAD > size:
            res.problem, res.problem_offset = "torn record header", pos
            break
        opcode, length = struct.unpack_from("<BQ", m, pos)
        if opcode not in _KNOWN:
            res.problem, res.problem_offset = f"unknown record opcode 0x{opcode:02x}", pos
            break
        end = pos + _RECORD_HEAD + length
        if end > size:
            res.problem, res.problem_offset = f"torn {Opcode(opcode).name} record", pos
            break
        stream = ReadDataStream(io.BytesIO(m[pos + _RECORD_HEAD : end]))
        try:
            if opcode == Opcode.HEADER:
                res.header = Header.read(stream)
            elif opcode == Opcode.CHUNK:
                chunk = Chunk.read(stream)
                messages, schemas, channels = _parse_chunk(chunk)
                for s in schemas:
                    res.schemas[s.id] = s
                for c in channels:
                    res.channels[c.id] = c
                last_chunk = ScannedChunk(pos, end - pos, chunk, messages, end)
                res.chunks.append(last_chunk)
            elif opcode == Opcode.MESSAGE_INDEX:
                if last_chunk is None or last_chunk.index_end != pos:
                    raise ValueError("message index not directly after its chunk")
                last_chunk.index_offsets[MessageIndex.read(stream).channel_id] = pos
                last_chunk.index_end = end
            elif opcode == Opcode.ATTACHMENT:
                res.attachments.append((pos, end - pos, Attachment.read(stream)))
            elif opcode == Opcode.METADATA:
                res.metadata.append((pos, end - pos, Metadata.read(stream)))
            elif opcode == Opcode.SCHEMA:
                s = Schema.read(stream)
                res.schemas[s.id] = s
            elif opcode == Opcode.CHANNEL:
                c = Channel.read(stream)
                res.channels[c.id] = c
            elif opcode == Opcode.DATA_END:
                res.data_end_offset = pos
                res.good_end = pos
                _scan_summary(m, size, end, res)
                return res
            elif opcode == Opcode.FOOTER:
                raise ValueError("footer before the data-end record")
            # Message records outside chunks and anything else known: accepted, not indexed.
        except (McapError, ValueError, struct.error, UnicodeDecodeError) as exc:
            res.problem, res.problem_offset = f"garbled {Opcode(opcode).name} record: {exc}", pos
            break
        pos = end
        res.good_end = pos
    return res


def _scan_summary(m: mmap.mmap, size: int, pos: int, res: ScanResult) -> None:
    """After DataEnd: find the footer and the trailing magic (records are skipped, not parsed)."""
    while pos + _RECORD_HEAD <= size:
        opcode, length = struct.unpack_from("<BQ", m, pos)
        end = pos + _RECORD_HEAD + length
        if opcode not in _KNOWN or end > size:
            break
        if opcode == Opcode.FOOTER:
            res.footer = Footer.read(ReadDataStream(io.BytesIO(m[pos + _RECORD_HEAD : end])))
            res.trailing_magic = m[end : end + len(MAGIC)] == MAGIC and end + len(MAGIC) == size
            if not res.trailing_magic:
                res.problem, res.problem_offset = "bad or missing trailing magic", end
            return
        pos = end
    res.problem, res.problem_offset = "torn summary section", pos
