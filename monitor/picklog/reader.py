"""Read picks back from pick-log files, by time window through the chunk index.

Finished files are read with the seeking reader, which selects chunks by their time bounds in the
chunk index (half-open window ``[start_ns, end_ns)``). An unfinished or torn file (no trailing
magic) falls back to the stream reader with ``log_time_order=False`` and stops at the torn tail.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.records import Channel, Message, Schema
from pydantic import ValidationError

from monitor.picklog.errors import CorruptMcapFile
from monitor.picklog.record import PickRecord
from monitor.picklog.scan import MAGIC
from monitor.picklog.schemas import Topics

__all__ = ["StoredPick", "file_time_range", "find_picks", "has_trailing_magic", "read_picks"]


@dataclass
class StoredPick:
    """One pick as stored: its record, the topics of its messages, and raw message bytes."""

    path: Path
    sequence: int
    record: PickRecord
    topics: list[str] = field(default_factory=list)
    raw: dict[str, list[bytes]] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """Every topic the record announces is present, and nothing else."""
        return sorted(self.topics) == sorted(self.record.topics)


def has_trailing_magic(path: Path) -> bool:
    with open(path, "rb") as f:
        size = f.seek(0, 2)
        if size < 2 * len(MAGIC):
            return False
        f.seek(size - len(MAGIC))
        return f.read(len(MAGIC)) == MAGIC


def _messages(
    path: Path, start_ns: int | None, end_ns: int | None
) -> Iterator[tuple[Schema | None, Channel, Message]]:
    with open(path, "rb") as f:
        if has_trailing_magic(path):
            yield from SeekingReader(f).iter_messages(
                log_time_order=False, starting_at=start_ns, ending_before=end_ns
            )
            return
        try:
            yield from NonSeekingReader(f).iter_messages(
                log_time_order=False, starting_at=start_ns, ending_before=end_ns
            )
        except (McapError, ValueError, EOFError, struct.error):
            return  # the torn tail of an unfinished file: what came before is complete


def read_picks(
    path: str | Path, start_ns: int | None = None, end_ns: int | None = None
) -> Iterator[StoredPick]:
    """Picks whose capture time is in ``[start_ns, end_ns)``, in file order.

    Raises :class:`CorruptMcapFile` for a file that cannot be read or a record that does not parse.
    """
    p = Path(path)
    current: StoredPick | None = None
    pending: list[tuple[str, bytes]] = []
    try:
        for _schema, channel, msg in _messages(p, start_ns, end_ns):
            if msg.sequence == 0:
                continue  # per-file messages (camera calibration)
            if current is not None and msg.sequence != current.sequence:
                yield current
                current = None
            if channel.topic == Topics.RECORD:
                try:
                    record = PickRecord.model_validate(json.loads(msg.data))
                except (ValidationError, ValueError) as exc:
                    raise CorruptMcapFile(str(p), f"pick record does not parse: {exc}") from exc
                current = StoredPick(p, msg.sequence, record)
                for topic, data in pending:
                    current.topics.append(topic)
                    current.raw.setdefault(topic, []).append(data)
                pending = []
            if current is None:
                pending.append((channel.topic, msg.data))
                continue
            current.topics.append(channel.topic)
            current.raw.setdefault(channel.topic, []).append(msg.data)
    except McapError as exc:
        raise CorruptMcapFile(str(p), f"not a readable MCAP file ({exc})") from exc
    if current is not None:
        yield current


def file_time_range(path: Path) -> tuple[int, int] | None:
    """``(first, last)`` message log time of a finished file from its statistics record (ns), or
    ``None`` for a file without a summary."""
    if not has_trailing_magic(path):
        return None
    try:
        with open(path, "rb") as f:
            summary = SeekingReader(f).get_summary()
    except (McapError, ValueError, struct.error) as exc:
        raise CorruptMcapFile(str(path), f"summary does not parse ({exc})") from exc
    if summary is None or summary.statistics is None:
        return None
    return summary.statistics.message_start_time, summary.statistics.message_end_time


def find_picks(
    directory: str | Path, start_ns: int | None = None, end_ns: int | None = None
) -> Iterator[StoredPick]:
    """Picks with capture time in ``[start_ns, end_ns)`` across the finished files of
    ``directory``: files outside the window are skipped by their statistics, chunks by the chunk
    index. Files in name (= opening time) order."""
    for path in sorted(Path(directory).glob("*.mcap")):
        span = file_time_range(path)
        if span is not None:
            first, last = span
            if (end_ns is not None and first >= end_ns) or (
                start_ns is not None and last < start_ns
            ):
                continue
        yield from read_picks(path, start_ns, end_ns)
