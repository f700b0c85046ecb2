"""Verify a pick-log file: readable, every message decodes with the file's own schemas, the counts
match the statistics record, and every pick has all the messages its record announces."""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from pydantic import ValidationError

from monitor.picklog.errors import CorruptMcapFile
from monitor.picklog.record import PickRecord
from monitor.picklog.scan import scan_file
from monitor.picklog.schemas import PICK_RECORD_SCHEMA_NAME, Topics

__all__ = ["VerifyReport", "verify_file"]


class JsonDecoderFactory(McapDecoderFactory):
    """Decodes ``json`` messages (strict UTF-8 JSON)."""

    def decoder_for(
        self, message_encoding: str, schema: Schema | None
    ) -> Callable[[bytes], Any] | None:
        if message_encoding != "json":
            return None
        return lambda data: json.loads(data.decode("utf-8"))


@dataclass
class VerifyReport:
    path: Path
    problems: list[str] = field(default_factory=list)
    messages: int = 0
    chunks: int = 0
    picks: int = 0
    incomplete_picks: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    statistics: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "ok": self.ok,
            "problems": self.problems,
            "messages": self.messages,
            "chunks": self.chunks,
            "picks": self.picks,
            "incomplete_picks": self.incomplete_picks,
            "counts": self.counts,
            "statistics": self.statistics,
        }


def verify_file(path: str | Path) -> VerifyReport:
    """Check ``path``; problems go into the report. Raises :class:`CorruptMcapFile` only when the
    file cannot be opened at all (missing, unreadable)."""
    p = Path(path)
    report = VerifyReport(p)
    try:
        scan = scan_file(p)
    except OSError as exc:
        raise CorruptMcapFile(str(p), f"cannot be read ({exc.strerror or exc})") from exc
    if scan.problem is not None or not scan.finished:
        where = f" at byte {scan.problem_offset}" if scan.problem_offset is not None else ""
        hint = " (unfinished or torn: 'calwatch review repair' fixes it)" if scan.header else ""
        report.problems.append(f"{scan.problem or 'no summary'}{where}{hint}")
        return report
    try:
        _decode_all(p, report)
    except (McapError, ValueError, KeyError) as exc:
        report.problems.append(f"cannot be read: {exc}")
    return report


def _decode_all(p: Path, report: VerifyReport) -> None:
    counts: Counter[str] = Counter()
    by_seq: dict[int, list[str]] = defaultdict(list)
    records: dict[int, PickRecord] = {}
    with open(p, "rb") as f:
        reader = SeekingReader(
            f, validate_crcs=True, decoder_factories=[DecoderFactory(), JsonDecoderFactory()]
        )
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            report.problems.append("no statistics record in the summary")
            return
        for schema, channel, msg, _decoded in reader.iter_decoded_messages(log_time_order=False):
            counts[channel.topic] += 1
            if msg.sequence > 0:
                by_seq[msg.sequence].append(channel.topic)
            if schema is not None and schema.name == PICK_RECORD_SCHEMA_NAME:
                try:
                    records[msg.sequence] = PickRecord.model_validate(json.loads(msg.data))
                except (ValidationError, ValueError) as exc:
                    report.problems.append(f"pick record #{msg.sequence} does not parse: {exc}")
        stats = summary.statistics
        report.messages = sum(counts.values())
        report.chunks = len(summary.chunk_indexes)
        report.counts = dict(sorted(counts.items()))
        report.statistics = {
            "message_count": stats.message_count,
            "chunk_count": stats.chunk_count,
            "attachment_count": stats.attachment_count,
            "metadata_count": stats.metadata_count,
        }
        if stats.message_count != report.messages:
            report.problems.append(
                f"statistics say {stats.message_count} messages, {report.messages} were read"
            )
        if stats.chunk_count != report.chunks:
            report.problems.append(
                f"statistics say {stats.chunk_count} chunks, the index has {report.chunks}"
            )
        for cid, n in stats.channel_message_counts.items():
            topic = summary.channels[cid].topic
            if counts.get(topic, 0) != n:
                report.problems.append(
                    f"statistics say {n} messages on {topic}, {counts.get(topic, 0)} were read"
                )
        for seq, topics in sorted(by_seq.items()):
            record = records.get(seq)
            if record is None:
                report.problems.append(f"pick #{seq} has messages but no {Topics.RECORD} record")
                continue
            if sorted(topics) != sorted(record.topics):
                report.incomplete_picks.append(record.pick_id)
        report.picks = len(records)
        if report.incomplete_picks:
            report.problems.append(
                f"{len(report.incomplete_picks)} picks miss messages their record announces"
            )
