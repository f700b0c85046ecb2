"""A record-level scan of an MCAP file that tolerates a torn tail (for repair and verify).

Reads records front to back with their byte offsets and checks each chunk's CRC and contents. At
a record that is incomplete or garbled it resynchronises: it searches forward, byte by byte, for
the next chunk whose CRC holds (or the data-end record of a finished file) and goes on from
there, listing the bytes it skipped; with nothing valid after it, the record is the file's torn
tail and the scan stops. What it returns is enough to rebuild a summary: schemas, channels,
per-chunk message indexes, attachment and metadata indexes.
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

__all__ = ["MAGIC", "ScanResult", "ScannedChunk", "Skipped", "scan_file"]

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
    defines: set[int] = field(default_factory=set)  # channel ids whose Channel record it holds

    @property
    def channels(self) -> set[int]:
        return {m.channel_id for _, m in self.messages}

    @property
    def indexes_complete(self) -> bool:
        return set(self.index_offsets) == self.channels


@dataclass(frozen=True)
class Skipped:
    """Bytes ``[start, end)`` of the data section the scan could not read and skipped."""

    start: int
    end: int
    problem: str

    def to_dict(self) -> dict[str, object]:
        return {"start": self.start, "end": self.end, "problem": self.problem}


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
    problem: str | None = None  # the first thing wrong (None: clean)
    problem_offset: int | None = None
    skipped: list[Skipped] = field(default_factory=list)  # damage with valid records after it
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
    if messages:  # the time bounds are outside the CRC: a flipped bit there misleads readers
        times = [m.log_time for _, m in messages]
        if (min(times), max(times)) != (chunk.message_start_time, chunk.message_end_time):
            raise ValueError("chunk time bounds do not match its messages")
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
    while pos < size:
        problem = _record(m, size, pos, res, last_chunk)
        if isinstance(problem, ScannedChunk):
            last_chunk = problem
        elif problem is not None:
            if res.problem is None:
                res.problem, res.problem_offset = problem, pos
            nxt = _resync(m, size, pos + 1)
            if nxt is None:
                break  # nothing valid after it: the torn tail
            res.skipped.append(Skipped(pos, nxt, problem))
            pos, last_chunk = nxt, None
            continue
        if res.data_end_offset is not None:
            return res
        pos = _record_end(m, pos)
        res.good_end = pos
    return res


def _record_end(m: mmap.mmap, pos: int) -> int:
    _, length = struct.unpack_from("<BQ", m, pos)
    return int(pos + _RECORD_HEAD + length)


def _record(
    m: mmap.mmap, size: int, pos: int, res: ScanResult, last_chunk: ScannedChunk | None
) -> ScannedChunk | str | None:
    """Read the record at ``pos`` into ``res``: the new chunk, a problem, or ``None``."""
    if pos + _RECORD_HEAD > size:
        return "torn record header"
    opcode, length = struct.unpack_from("<BQ", m, pos)
    if opcode not in _KNOWN:
        return f"unknown record opcode 0x{opcode:02x}"
    end = pos + _RECORD_HEAD + length
    if end > size:
        return f"torn {Opcode(opcode).name} record"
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
            scanned = ScannedChunk(
                pos, end - pos, chunk, messages, end, defines={c.id for c in channels}
            )
            res.chunks.append(scanned)
            return scanned
        elif opcode == Opcode.MESSAGE_INDEX:
            if last_chunk is None or last_chunk.index_end != pos:
                raise ValueError("message index not directly after its chunk")
            last_chunk.index_offsets[MessageIndex.read(stream).channel_id] = pos
            last_chunk.index_end = end
            return last_chunk
        elif opcode == Opcode.ATTACHMENT:
            res.attachments.append((pos, end - pos, Attachment.read(stream)))
        elif opcode == Opcode.METADATA:
            res.metadata.append((pos, end - pos, Metadata.read(stream)))
        elif opcode == Opcode.SCHEMA:
            schema = Schema.read(stream)
            res.schemas[schema.id] = schema
        elif opcode == Opcode.CHANNEL:
            channel = Channel.read(stream)
            res.channels[channel.id] = channel
        elif opcode == Opcode.DATA_END:
            res.data_end_offset = pos
            res.good_end = pos
            _scan_summary(m, size, end, res)
        elif opcode == Opcode.FOOTER:
            raise ValueError("footer before the data-end record")
        # Message records outside chunks and anything else known: accepted, not indexed.
    except (McapError, ValueError, struct.error, UnicodeDecodeError) as exc:
        return f"garbled {Opcode(opcode).name} record: {exc}"
    return None


def _resync(m: mmap.mmap, size: int, start: int) -> int | None:
    """Offset of the next record after damage: a chunk whose CRC holds, or the data-end record
    that the footer of a finished file points after; ``None`` when there is none."""
    pos = start
    while pos + _RECORD_HEAD <= size:
        hits = [i for i in (m.find(b"\x06", pos), m.find(b"\x0f", pos)) if i >= 0]
        if not hits:
            return None
        i = min(hits)
        if _valid_chunk_at(m, size, i) or _data_end_at(m, size, i):
            return i
        pos = i + 1
    return None


def _valid_chunk_at(m: mmap.mmap, size: int, i: int) -> bool:
    if i + _RECORD_HEAD > size or m[i] != Opcode.CHUNK:
        return False
    (length,) = struct.unpack_from("<Q", m, i + 1)
    end = i + _RECORD_HEAD + length
    if end > size or length < 8 + 8 + 8 + 4 + 4 + 8:
        return False
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(m[i + _RECORD_HEAD : end])))
        if chunk.uncompressed_crc == 0:
            return False  # without a CRC a match would prove nothing
        _parse_chunk(chunk)
    except (McapError, ValueError, struct.error, UnicodeDecodeError):
        return False
    return True


_FOOTER_LEN = _RECORD_HEAD + 8 + 8 + 4
_DATA_END_LEN = _RECORD_HEAD + 4


def _data_end_at(m: mmap.mmap, size: int, i: int) -> bool:
    footer = size - len(MAGIC) - _FOOTER_LEN
    if m[i] != Opcode.DATA_END or footer < i + _DATA_END_LEN or m[size - len(MAGIC) :] != MAGIC:
        return False
    (length,) = struct.unpack_from("<Q", m, i + 1)
    if length != 4 or m[footer] != Opcode.FOOTER:
        return False
    (summary_start,) = struct.unpack_from("<Q", m, footer + _RECORD_HEAD)
    return bool(summary_start == i + _DATA_END_LEN or (summary_start == 0 and footer == i + 13))


def _scan_summary(m: mmap.mmap, size: int, pos: int, res: ScanResult) -> None:
    """After DataEnd: find the footer and the trailing magic (records are skipped, not parsed)."""
    while pos + _RECORD_HEAD <= size:
        opcode, length = struct.unpack_from("<BQ", m, pos)
        end = pos + _RECORD_HEAD + length
        if opcode not in _KNOWN or end > size:
            break
        if opcode in (Opcode.SCHEMA, Opcode.CHANNEL):  # the summary's copies: they restore
            _summary_record(m, pos, end, opcode, res)  # what a damaged first chunk defined
        if opcode == Opcode.FOOTER:
            res.footer = Footer.read(ReadDataStream(io.BytesIO(m[pos + _RECORD_HEAD : end])))
            res.trailing_magic = m[end : end + len(MAGIC)] == MAGIC and end + len(MAGIC) == size
            if not res.trailing_magic:
                res.problem, res.problem_offset = "bad or missing trailing magic", end
            return
        pos = end
    res.problem, res.problem_offset = "torn summary section", pos


def _summary_record(m: mmap.mmap, pos: int, end: int, opcode: int, res: ScanResult) -> None:
    stream = ReadDataStream(io.BytesIO(m[pos + _RECORD_HEAD : end]))
    try:
        if opcode == Opcode.SCHEMA:
            schema = Schema.read(stream)
            res.schemas.setdefault(schema.id, schema)
        else:
            channel = Channel.read(stream)
            res.channels.setdefault(channel.id, channel)
    except (McapError, ValueError, struct.error, UnicodeDecodeError):
        return  # a damaged summary record: the data section's own copy is what counts
