"""Repair an unfinished or torn MCAP file in place so that every reader opens it.

A crash leaves ``*.mcap.active`` without a summary and maybe with a torn last record. Repair scans
the records (:mod:`monitor.picklog.scan`), keeps every complete one (a torn last chunk is a pick
that was never complete: it is dropped whole), rebuilds the message indexes of the last chunk if
they were torn, truncates there and appends DataEnd, a fresh summary, the footer and the magic.
Everything is fsynced before returning. A file that was finished already is left alone.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.records import Header

from monitor.picklog.errors import CorruptMcapFile, PickLogWriteError
from monitor.picklog.pickfile import ACTIVE_SUFFIX, FINISHED_SUFFIX, fsync_dir
from monitor.picklog.scan import MAGIC, ScanResult, scan_file
from monitor.picklog.summary import message_indexes, write_summary

__all__ = ["RepairReport", "repair_file", "repair_leftovers"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RepairReport:
    path: Path
    repaired: bool  # False: the file was complete already
    chunks: int
    messages: int
    dropped_bytes: int
    problem: str | None  # what was wrong before the repair

    def to_dict(self) -> dict[str, object]:
        return {
            "path": str(self.path),
            "repaired": self.repaired,
            "chunks": self.chunks,
            "messages": self.messages,
            "dropped_bytes": self.dropped_bytes,
            "problem": self.problem,
        }


def _count(scan: ScanResult) -> tuple[int, int]:
    return len(scan.chunks), sum(len(c.messages) for c in scan.chunks)


def repair_file(path: str | Path) -> RepairReport:
    """Repair ``path`` in place (see the module docstring); raise :class:`CorruptMcapFile` for a
    file that is not MCAP at all and :class:`PickLogWriteError` when it cannot be rewritten."""
    p = Path(path)
    try:
        scan = scan_file(p)
    except FileNotFoundError as exc:
        raise CorruptMcapFile(str(p), "no such file") from exc
    except OSError as exc:
        raise CorruptMcapFile(str(p), f"cannot be read ({exc.strerror or exc})") from exc
    chunks, messages = _count(scan)
    if scan.finished and scan.problem is None:
        return RepairReport(p, False, chunks, messages, 0, None)
    fresh = scan.size < len(MAGIC) + 9 and MAGIC.startswith(_head(p, scan.size))
    if scan.header is None and not fresh:
        raise CorruptMcapFile(str(p), scan.problem or "no MCAP header", scan.problem_offset)
    cut = scan.data_end_offset if scan.data_end_offset is not None else scan.good_end
    last = scan.chunks[-1] if scan.chunks else None
    rebuild_last = last is not None and not last.indexes_complete
    if last is not None and rebuild_last:
        cut = last.offset + last.length
    try:
        with open(p, "r+b") as f:
            if fresh or scan.header is None:
                f.truncate(0)
                b = RecordBuilder()
                Header(profile="", library="calwatch picklog repair").write(b)
                f.write(MAGIC + b.end())  # type: ignore[no-untyped-call]
                cut = f.tell()
            f.truncate(cut)
            f.seek(cut)
            if last is not None and rebuild_last:
                b = RecordBuilder()
                last.index_offsets = {}
                for index in message_indexes(last):
                    last.index_offsets[index.channel_id] = cut + b.count
                    index.write(b)
                f.write(b.end())  # type: ignore[no-untyped-call]
                last.index_end = f.tell()
            write_summary(f, f.tell(), scan, scan.chunks)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise PickLogWriteError(str(p), f"repair failed: {exc.strerror or exc}") from exc
    dropped = max(0, scan.size - cut)
    log.warning(
        "pick log: repaired %s (%s): kept %d chunks, %d messages, dropped %d bytes",
        p,
        scan.problem or "no summary",
        chunks,
        messages,
        dropped,
    )
    return RepairReport(p, True, chunks, messages, dropped, scan.problem or "no summary")


def _head(p: Path, size: int) -> bytes:
    with open(p, "rb") as f:
        return f.read(min(size, len(MAGIC)))


def repair_leftovers(directory: Path) -> list[RepairReport]:
    """At start-up: repair every ``*.mcap.active`` in ``directory`` and rename it to ``.mcap``.

    A leftover that is not MCAP at all is renamed ``*.mcap.corrupt`` (kept for inspection) so it
    does not block the next start."""
    reports = []
    for active in sorted(directory.glob(f"*{ACTIVE_SUFFIX}")):
        stem = active.name.removesuffix(ACTIVE_SUFFIX)
        try:
            report = repair_file(active)
        except CorruptMcapFile as exc:
            log.error("pick log: %s; kept as %s.mcap.corrupt", exc, stem)
            os.replace(active, active.with_name(stem + ".mcap.corrupt"))
            continue
        final = active.with_name(stem + FINISHED_SUFFIX)
        n = 0
        while final.exists():  # never overwrite a finished file
            n += 1
            final = active.with_name(f"{stem}.repaired{n}{FINISHED_SUFFIX}")
        os.replace(active, final)
        reports.append(
            RepairReport(
                final,
                report.repaired,
                report.chunks,
                report.messages,
                report.dropped_bytes,
                report.problem,
            )
        )
    if reports:
        fsync_dir(directory)
    return reports
