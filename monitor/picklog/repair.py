"""Repair an unfinished or damaged MCAP file so that every reader opens it, losing no intact pick.

The scan (:mod:`monitor.picklog.scan`) reads every record, checks each chunk's CRC and
resynchronises after damage on the next valid chunk. What repair does depends on what it found:

- **Only the tail is bad** (a crash left ``*.mcap.active`` without a summary, maybe with a torn
  last record, and nothing valid after it): repaired *in place*. The torn last chunk is a pick
  that was never complete and is dropped; the message indexes of the last chunk are rebuilt if
  they were torn; DataEnd, a fresh summary, the footer and the magic are appended. A finished
  file whose summary alone is damaged gets a new summary (its data section is kept byte for
  byte).
- **Damage in the middle** (a bad chunk with intact chunks after it, e.g. a flipped bit): the
  original is never touched. Every intact chunk is copied, with rebuilt message indexes and
  summary, into a new file beside it (``<name>.repaired.mcap``, or ``.repaired<n>.mcap`` if that
  exists), which is verified before it is reported; the damaged chunks are listed.

Refused, touching nothing: a symbolic link (repair the file by its own path), anything but a
regular file, an empty file or one that holds no MCAP header (nothing to keep), and a file that
is not MCAP at all. Everything written is fsynced before returning. A finished, intact file is
left alone.
"""

from __future__ import annotations

import dataclasses
import logging
import mmap
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import RecordBuilder
from mcap.records import Header

from monitor.picklog.errors import CorruptMcapFile, PickLogWriteError, RepairRefused
from monitor.picklog.pickfile import ACTIVE_SUFFIX, FINISHED_SUFFIX, fsync_dir
from monitor.picklog.scan import MAGIC, ScannedChunk, ScanResult, Skipped, scan_file
from monitor.picklog.summary import message_indexes, write_summary
from monitor.picklog.verify import verify_file

__all__ = ["RepairReport", "repair_file", "repair_leftovers", "repaired_name"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RepairReport:
    path: Path  # the file repaired (the input)
    repaired: bool  # False: the file was complete already
    chunks: int  # chunks kept
    messages: int  # messages kept
    dropped_bytes: int  # bytes of the input not in the result
    problem: str | None  # what was wrong before the repair
    output: Path | None = None  # where the repaired file is (== path when in place)
    picks: int = 0  # picks kept (chunks of pick messages)
    skipped: list[Skipped] = field(default_factory=list)  # damaged ranges left out

    @property
    def in_place(self) -> bool:
        return self.output is None or self.output == self.path

    def to_dict(self) -> dict[str, object]:
        return {
            "path": str(self.path),
            "repaired": self.repaired,
            "in_place": self.in_place,
            "output": str(self.output or self.path),
            "chunks": self.chunks,
            "messages": self.messages,
            "picks": self.picks,
            "dropped_bytes": self.dropped_bytes,
            "skipped": [s.to_dict() for s in self.skipped],
            "problem": self.problem,
        }


def _count(chunks: list[ScannedChunk]) -> tuple[int, int, int]:
    picks = {m.sequence for c in chunks for _, m in c.messages if m.sequence > 0}
    return len(chunks), sum(len(c.messages) for c in chunks), len(picks)


def repaired_name(path: Path) -> Path:
    """``x.mcap`` / ``x.mcap.active`` -> ``x.repaired.mcap`` (``x.repaired2.mcap``, ... when
    taken): where a repair that must not touch its input writes."""
    stem = path.name.removesuffix(ACTIVE_SUFFIX).removesuffix(FINISHED_SUFFIX)
    n = 1
    while True:
        out = path.with_name(f"{stem}.repaired{'' if n == 1 else n}{FINISHED_SUFFIX}")
        if not out.exists() and not out.is_symlink():
            return out
        n += 1


def _check_regular(p: Path) -> None:
    try:
        st = os.lstat(p)
    except FileNotFoundError as exc:
        raise CorruptMcapFile(str(p), "no such file") from exc
    except OSError as exc:
        raise CorruptMcapFile(str(p), f"cannot be read ({exc.strerror or exc})") from exc
    if stat.S_ISLNK(st.st_mode):
        raise RepairRefused(
            str(p), f"a symbolic link (to {os.readlink(p)}): repair the file by its own path"
        )
    if not stat.S_ISREG(st.st_mode):
        raise RepairRefused(str(p), "not a regular file")


def repair_file(path: str | Path) -> RepairReport:
    """Repair ``path`` (see the module docstring). Raises :class:`RepairRefused` and
    :class:`CorruptMcapFile` for files it leaves alone, :class:`PickLogWriteError` when the
    result cannot be written."""
    p = Path(path)
    _check_regular(p)
    try:
        scan = scan_file(p)
    except OSError as exc:
        raise CorruptMcapFile(str(p), f"cannot be read ({exc.strerror or exc})") from exc
    chunks, messages, picks = _count(scan.chunks)
    if scan.finished and scan.problem is None:
        return RepairReport(p, False, chunks, messages, 0, None, p, picks)
    if scan.size == 0:
        raise RepairRefused(str(p), "empty file (0 bytes): nothing to repair, left as it is")
    if scan.header is None:
        if scan.size < len(MAGIC) + 9 and MAGIC.startswith(_head(p, scan.size)):
            raise RepairRefused(
                str(p), f"holds no MCAP header ({scan.size} bytes): nothing to keep, left as it is"
            )
        raise CorruptMcapFile(str(p), scan.problem or "no MCAP header", scan.problem_offset)
    problem = scan.problem or "no summary"
    if scan.skipped:
        out = repaired_name(p)
        _write_beside(p, out, scan)
        dropped = sum(s.end - s.start for s in scan.skipped)
        log.warning(
            "pick log: %s is damaged (%s): wrote %s with %d chunks, %d picks; skipped %d "
            "damaged ranges (%d bytes); the original is left as it is",
            p,
            problem,
            out,
            chunks,
            picks,
            len(scan.skipped),
            dropped,
        )
        return RepairReport(
            p, True, chunks, messages, dropped, problem, out, picks, list(scan.skipped)
        )
    dropped = _repair_tail(p, scan)
    log.warning(
        "pick log: repaired %s (%s): kept %d chunks, %d picks, dropped %d bytes",
        p,
        problem,
        chunks,
        picks,
        dropped,
    )
    return RepairReport(p, True, chunks, messages, dropped, problem, p, picks)


def _repair_tail(p: Path, scan: ScanResult) -> int:
    """Truncate the torn tail (or the damaged summary) and append a summary; bytes dropped."""
    cut = scan.data_end_offset if scan.data_end_offset is not None else scan.good_end
    last = scan.chunks[-1] if scan.chunks else None
    rebuild_last = last is not None and not last.indexes_complete
    if last is not None and rebuild_last:
        cut = last.offset + last.length
    try:
        fd = os.open(p, os.O_RDWR | os.O_NOFOLLOW)
        with os.fdopen(fd, "r+b") as f:
            f.truncate(cut)
            f.seek(cut)
            if last is not None and rebuild_last:
                last.index_offsets = {}
                _write_indexes(f, last)
            write_summary(f, f.tell(), scan, scan.chunks)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise PickLogWriteError(str(p), f"repair failed: {exc.strerror or exc}") from exc
    return max(0, scan.size - cut)


def _write_indexes(f: BinaryIO, chunk: ScannedChunk) -> None:
    """Write ``chunk``'s message indexes at ``f.tell()``, recording their offsets in it."""
    start = f.tell()
    b = RecordBuilder()
    for index in message_indexes(chunk):
        chunk.index_offsets[index.channel_id] = start + b.count
        index.write(b)
    f.write(b.end())  # type: ignore[no-untyped-call]
    chunk.index_end = f.tell()


def _write_beside(p: Path, out: Path, scan: ScanResult) -> None:
    """Copy every intact record of ``p`` into the new file ``out``, summary rebuilt, verified."""
    new = ScanResult(size=0, header=scan.header, schemas=scan.schemas, channels=scan.channels)
    try:
        f = open(out, "xb")  # noqa: SIM115 (never overwrite: closed below)
    except OSError as exc:
        raise PickLogWriteError(str(out), f"repair failed: {exc.strerror or exc}") from exc
    try:
        with f, open(p, "rb") as src, mmap.mmap(src.fileno(), 0, access=mmap.ACCESS_READ) as m:
            _copy_records(m, f, scan, new)
            write_summary(f, f.tell(), new, new.chunks)
            f.flush()
            os.fsync(f.fileno())
        fsync_dir(out.parent)
    except OSError as exc:
        out.unlink(missing_ok=True)  # ours (created exclusively above), incomplete
        raise PickLogWriteError(str(out), f"repair failed: {exc.strerror or exc}") from exc
    report = verify_file(out)
    if not report.ok:
        out.unlink(missing_ok=True)
        raise CorruptMcapFile(
            str(p), "the repaired copy does not verify: " + "; ".join(report.problems)
        )


def _copy_records(m: mmap.mmap, f: BinaryIO, scan: ScanResult, new: ScanResult) -> None:
    header = scan.header
    assert header is not None
    b = RecordBuilder()
    Header(profile=header.profile, library=header.library).write(b)
    f.write(MAGIC + b.end())  # type: ignore[no-untyped-call]
    for off, length, md in scan.metadata:
        new.metadata.append((f.tell(), length, md))
        f.write(m[off : off + length])
    for off, length, att in scan.attachments:
        new.attachments.append((f.tell(), length, att))
        f.write(m[off : off + length])
    # a channel whose defining chunk was damaged: its schema and channel records (from the
    # summary of a finished file) go before the chunks, so every kept message stays readable
    defined = {cid for c in scan.chunks for cid in c.defines}
    used = {m_.channel_id for c in scan.chunks for _, m_ in c.messages}
    missing = [scan.channels[cid] for cid in sorted(used - defined) if cid in scan.channels]
    b = RecordBuilder()
    for sid in sorted({c.schema_id for c in missing} - {0}):
        if sid in scan.schemas:
            scan.schemas[sid].write(b)
    for channel in missing:
        channel.write(b)
    f.write(b.end())  # type: ignore[no-untyped-call]
    for c in scan.chunks:
        start = f.tell()
        f.write(m[c.offset : c.offset + c.length])
        copy = ScannedChunk(start, c.length, c.chunk, c.messages, start + c.length)
        _write_indexes(f, copy)
        new.chunks.append(copy)


def _head(p: Path, size: int) -> bytes:
    with open(p, "rb") as f:
        return f.read(min(size, len(MAGIC)))


def repair_leftovers(directory: Path) -> list[RepairReport]:
    """At start-up: repair every ``*.mcap.active`` in ``directory`` and rename it to ``.mcap``.

    A leftover that holds nothing (empty, or cut inside its header: the writer died opening it)
    is removed; one that is not MCAP at all is renamed ``*.mcap.corrupt`` (kept for inspection)
    so it does not block the next start; one damaged in the middle is repaired into
    ``*.repaired.mcap`` and the original kept as ``*.mcap.corrupt``; a symbolic link is left
    alone. The reports name the finished files."""
    reports = []
    for active in sorted(directory.glob(f"*{ACTIVE_SUFFIX}")):
        stem = active.name.removesuffix(ACTIVE_SUFFIX)
        corrupt = active.with_name(stem + ".mcap.corrupt")
        try:
            report = repair_file(active)
        except RepairRefused as exc:
            if active.is_symlink() or not active.is_file():
                log.error("pick log: %s; left alone", exc)
            else:
                log.warning("pick log: %s; removed", exc)
                active.unlink()
            continue
        except CorruptMcapFile as exc:
            log.error("pick log: %s; kept as %s", exc, corrupt.name)
            os.replace(active, corrupt)
            continue
        if not report.in_place:
            os.replace(active, corrupt)
            log.error("pick log: damaged %s kept as %s", active.name, corrupt.name)
            reports.append(dataclasses.replace(report, path=report.output or active))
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
                final,
                report.picks,
            )
        )
    if reports:
        fsync_dir(directory)
    return reports
