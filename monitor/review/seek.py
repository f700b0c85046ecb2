"""Seek to one pick in a finished pick-log file through its summary's chunk index.

``mcap``'s ``SeekingReader`` parses every summary record in full (each chunk index with its
per-channel message-index map) before reading a chunk: ~50 us per chunk, i.e. 80 ms for a file
of 1,500 picks. Review needs one pick, so this reads the footer, walks the summary records taking
only the channels, the chunk index times and offsets and the attachment index, then reads the one
chunk (or the few chunks) whose time range holds the pick. Uncompressed chunks only (the pick log
never compresses them); anything else makes :func:`seek_pick` return ``None`` so the caller falls
back to the library reader. Layout per the MCAP specification (little-endian records: opcode u8,
length u64, fields).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from pydantic import ValidationError

from monitor.picklog.errors import CorruptMcapFile
from monitor.picklog.reader import StoredPick
from monitor.picklog.record import PickRecord
from monitor.picklog.scan import MAGIC
from monitor.picklog.schemas import Topics

__all__ = ["FileSummary", "read_attachment", "read_summary", "seek_pick"]

_OP_FOOTER = 0x02
_OP_CHANNEL = 0x04
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_CHUNK_INDEX = 0x08
_OP_ATTACHMENT = 0x09
_OP_ATTACHMENT_INDEX = 0x0A
_FOOTER_LEN = 1 + 8 + 20  # opcode, length, summary_start u64, summary_offset_start u64, crc u32


@dataclass
class FileSummary:
    """What review needs from a summary: channel topics, chunk times/offsets, attachments."""

    topics: dict[int, str] = field(default_factory=dict)  # channel id -> topic
    chunks: list[tuple[int, int, int, int]] = field(default_factory=list)  # start, end, off, len
    attachments: dict[str, tuple[int, int]] = field(default_factory=dict)  # name -> off, len


def _string(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    return buf[pos : pos + n].decode(), pos + n


def read_summary(f: BinaryIO, path: Path) -> FileSummary | None:
    """The summary of a finished file, or ``None`` when it has none (unfinished, torn)."""
    size = f.seek(0, 2)
    if size < 2 * len(MAGIC) + _FOOTER_LEN:
        return None
    f.seek(size - len(MAGIC) - _FOOTER_LEN)
    tail = f.read(_FOOTER_LEN + len(MAGIC))
    if tail[-len(MAGIC) :] != MAGIC or tail[0] != _OP_FOOTER:
        return None
    summary_start, offset_start = struct.unpack_from("<QQ", tail, 9)
    end = offset_start or size - len(MAGIC) - _FOOTER_LEN
    if summary_start == 0:
        return None
    if not len(MAGIC) <= summary_start <= end <= size:
        raise CorruptMcapFile(str(path), "footer points outside the file")
    f.seek(summary_start)
    buf = f.read(end - summary_start)
    out = FileSummary()
    pos = 0
    try:
        while pos < len(buf):
            op = buf[pos]
            (n,) = struct.unpack_from("<Q", buf, pos + 1)
            body = pos + 9
            if op == _OP_CHANNEL:
                cid, _schema = struct.unpack_from("<HH", buf, body)
                out.topics[cid], _ = _string(buf, body + 4)
            elif op == _OP_CHUNK_INDEX:
                t0, t1, off, length = struct.unpack_from("<QQQQ", buf, body)
                out.chunks.append((t0, t1, off, length))
            elif op == _OP_ATTACHMENT_INDEX:
                off, length = struct.unpack_from("<QQ", buf, body)
                name, _ = _string(buf, body + 40)
                out.attachments[name] = (off, length)
            pos = body + n
    except (struct.error, UnicodeDecodeError, IndexError) as exc:
        raise CorruptMcapFile(str(path), f"summary does not parse ({exc})", pos) from exc
    return out


def _chunk_messages(
    f: BinaryIO, path: Path, off: int, length: int
) -> list[tuple[int, int, bytes]] | None:
    """(channel id, sequence, data) of every message in the chunk at ``off``; ``None`` when
    the chunk is compressed."""
    f.seek(off)
    rec = f.read(length)
    try:
        if rec[0] != _OP_CHUNK:
            raise CorruptMcapFile(str(path), "the chunk index does not point at a chunk", off)
        pos = 9 + 8 + 8 + 8 + 4  # opcode, length, start, end, uncompressed size, crc
        compression, pos = _string(rec, pos)
        if compression:
            return None
        (n,) = struct.unpack_from("<Q", rec, pos)
        pos += 8
        records, i = rec[pos : pos + n], 0
        if len(records) != n:
            raise CorruptMcapFile(str(path), "chunk is truncated", off)
        out = []
        while i < n:
            op = records[i]
            (rlen,) = struct.unpack_from("<Q", records, i + 1)
            body = i + 9
            if op == _OP_MESSAGE:
                cid, seq = struct.unpack_from("<HI", records, body)
                out.append((cid, seq, records[body + 22 : body + rlen]))
            i = body + rlen
    except (struct.error, UnicodeDecodeError, IndexError) as exc:
        raise CorruptMcapFile(str(path), f"chunk does not parse ({exc})", off) from exc
    return out


def seek_pick(path: Path, time_ns: int, sequence: int) -> StoredPick | None:
    """The pick with message ``sequence`` at capture time ``time_ns`` in the finished file
    ``path``: only the chunks whose time range holds ``time_ns`` are read. ``None`` when the
    file has no summary or compressed chunks (use :func:`~monitor.picklog.read_picks`); raises
    :class:`CorruptMcapFile` when it is unreadable and ``LookupError`` when the pick is absent."""
    with open(path, "rb") as f:
        summary = read_summary(f, path)
        if summary is None:
            return None
        stored: StoredPick | None = None
        for t0, t1, off, length in summary.chunks:
            if not t0 <= time_ns <= t1:
                continue
            msgs = _chunk_messages(f, path, off, length)
            if msgs is None:
                return None
            mine = [(summary.topics.get(c, ""), d) for c, s, d in msgs if s == sequence]
            if not mine:
                continue
            if stored is None:
                record_data = next((d for t, d in mine if t == Topics.RECORD), None)
                if record_data is None:
                    continue
                try:
                    record = PickRecord.model_validate(json.loads(record_data))
                except (ValidationError, ValueError) as exc:
                    raise CorruptMcapFile(str(path), f"pick record does not parse: {exc}") from exc
                stored = StoredPick(path, sequence, record)
            for topic, data in mine:
                stored.topics.append(topic)
                stored.raw.setdefault(topic, []).append(data)
    if stored is None:
        raise LookupError(f"no pick with sequence {sequence} at {time_ns} in {path}")
    return stored


def read_attachment(path: Path, name: str) -> bytes | None:
    """The data of attachment ``name`` of a finished file through the attachment index, or
    ``None`` when the file has no summary or no such attachment."""
    with open(path, "rb") as f:
        summary = read_summary(f, path)
        if summary is None or name not in summary.attachments:
            return None
        off, length = summary.attachments[name]
        f.seek(off)
        rec = f.read(length)
    try:
        if rec[0] != _OP_ATTACHMENT:
            raise CorruptMcapFile(str(path), "the attachment index does not point at one", off)
        pos = 9 + 16  # opcode, length, log_time, create_time
        _name, pos = _string(rec, pos)
        _media, pos = _string(rec, pos)
        (n,) = struct.unpack_from("<Q", rec, pos)
        data = rec[pos + 8 : pos + 8 + n]
    except (struct.error, UnicodeDecodeError, IndexError) as exc:
        raise CorruptMcapFile(str(path), f"attachment does not parse ({exc})", off) from exc
    if len(data) != n:
        raise CorruptMcapFile(str(path), "attachment is truncated", off)
    return data
