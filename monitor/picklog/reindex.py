"""Rebuild the pick index from the pick-log files (``calwatch review reindex``, start-up catch-up).

Reads every pick record of each file, adds the ones the index does not hold, and reports the
rest: already indexed, duplicates, unreadable files and rows the index cannot hold (a value out
of range or an id with a control character in an old file), each skipped without costing another.
Then the index follows the directory: rows of files under it that are gone are marked
(``missing``; rows retention marked keep their mark), and rows of a marked file that is there
again (restored from a backup) are unmarked.
"""

from __future__ import annotations

import json
import struct
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, SeekingReader
from pydantic import ValidationError
from sqlalchemy import Engine, insert, select, tuple_
from sqlalchemy.exc import DBAPIError, IntegrityError

from monitor.picklog.errors import CorruptMcapFile, DuplicatePick
from monitor.picklog.index import first_line, is_transient
from monitor.picklog.pick_rows import (
    FileRemoval,
    PickIndexEntry,
    index_problem,
    indexed_files,
    mark_files_removed,
    unmark_files,
)
from monitor.picklog.pickfile import ACTIVE_SUFFIX, finished_name
from monitor.picklog.reader import has_trailing_magic
from monitor.picklog.record import PickRecord
from monitor.picklog.schemas import Topics
from registry.db.monitor_tables import picks

__all__ = ["ReindexReport", "reindex", "reindex_files"]


@dataclass
class ReindexReport:
    """What :func:`reindex` found: files read, picks seen, rows added, and what was wrong."""

    files: int = 0
    picks: int = 0
    inserted: int = 0
    already: int = 0
    duplicates: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    marked_missing: int = 0  # rows whose file is gone, marked now
    unmarked: int = 0  # rows of a marked file that is there again

    def to_dict(self) -> dict[str, Any]:
        return {
            "files": self.files,
            "picks": self.picks,
            "inserted": self.inserted,
            "already_indexed": self.already,
            "duplicates": list(self.duplicates),
            "problems": list(self.problems),
            "rows_marked_file_missing": self.marked_missing,
            "rows_unmarked": self.unmarked,
        }


def _records(path: Path) -> Iterator[tuple[int, PickRecord]]:
    """(sequence, record) of every pick in ``path``; an unfinished file up to its torn tail."""
    with open(path, "rb") as f:
        torn_ok = path.name.endswith(ACTIVE_SUFFIX)  # unfinished: read up to the torn tail
        if has_trailing_magic(path):
            it = SeekingReader(f).iter_messages(topics=[Topics.RECORD], log_time_order=False)
        elif torn_ok:
            it = NonSeekingReader(f).iter_messages(topics=[Topics.RECORD], log_time_order=False)
        else:
            raise CorruptMcapFile(
                str(path), "no summary: truncated or not MCAP (`calwatch review repair` it)"
            )
        try:
            for _s, _c, msg in it:
                try:
                    record = PickRecord.model_validate(json.loads(msg.data))
                except (ValidationError, ValueError) as exc:
                    raise CorruptMcapFile(str(path), f"pick record does not parse: {exc}") from exc
                yield msg.sequence, record
        except (McapError, EOFError, struct.error) as exc:
            if not torn_ok:
                raise CorruptMcapFile(str(path), f"not a readable MCAP file ({exc})") from exc


def _entries(path: Path) -> Iterator[PickIndexEntry]:
    final = finished_name(path) if path.name.endswith(ACTIVE_SUFFIX) else path
    for seq, r in _records(path):
        yield PickIndexEntry(
            pick_id=r.pick_id,
            camera=r.camera_serial,
            time_ns=r.time_ns,
            outcome=r.outcome.value,
            inliers=r.inliers,
            file=final.absolute(),
            sequence=seq,
            reprojection_rms_px=r.reprojection_rms_px,
        )


def reindex(
    engine: Engine,
    directory: str | Path,
    *,
    batch_size: int = 500,
    now_ns: int | None = None,
) -> ReindexReport:
    """Add to the index every pick of the pick-log files in ``directory`` it does not hold, and
    mark (at ``now_ns``, default the clock) the rows of files under it that are gone.

    Idempotent: a pick indexed at the same file and sequence is counted as ``already``; the same
    (camera, pick id) elsewhere is a duplicate (listed, not indexed). Unreadable files are listed
    in ``problems`` and skipped.
    """
    d = Path(directory)
    report = reindex_files(
        engine, sorted([*d.glob("*.mcap"), *d.glob("*" + ACTIVE_SUFFIX)]), batch_size=batch_size
    )
    _follow_files(engine, d, time.time_ns() if now_ns is None else now_ns, report)
    return report


def _present(path: Path) -> bool:
    """The finished file, or its ``.mcap.active`` name while it is written, is there."""
    active = path.with_name(path.name.removesuffix(".mcap") + ACTIVE_SUFFIX)
    return path.exists() or active.exists()


def _follow_files(engine: Engine, directory: Path, now_ns: int, report: ReindexReport) -> None:
    with engine.begin() as conn:
        files = indexed_files(conn, directory)
        gone = [f for f, marked in files.items() if not marked and not _present(f)]
        back = [f for f, marked in files.items() if marked and _present(f)]
        report.marked_missing = mark_files_removed(conn, gone, now_ns, FileRemoval.MISSING)
        report.unmarked = unmark_files(conn, back)


def reindex_files(engine: Engine, files: Sequence[Path], *, batch_size: int = 500) -> ReindexReport:
    """:func:`reindex` for the given pick-log ``files`` (e.g. the ones repaired at start-up)."""
    report = ReindexReport()
    for path in files:
        try:
            entries = list(_entries(path))
        except (CorruptMcapFile, OSError, ValueError) as exc:
            report.problems.append(str(exc))
            continue
        report.files += 1
        report.picks += len(entries)
        for i in range(0, len(entries), batch_size):
            _reindex_batch(engine, entries[i : i + batch_size], report)
    return report


def _reindex_batch(engine: Engine, batch: Sequence[PickIndexEntry], report: ReindexReport) -> None:
    valid = []
    for e in batch:
        problem = index_problem(e)
        if problem is None:
            valid.append(e)
        else:
            report.problems.append(
                f"{e.file}: pick {e.pick_id!r} (sequence {e.sequence}) not indexed: {problem}"
            )
    if not valid:
        return
    keys = [(e.camera, e.pick_id) for e in valid]
    with engine.connect() as conn:
        found = {
            (r.camera, r.pick_id): (r.file, r.sequence)
            for r in conn.execute(
                select(picks.c.camera, picks.c.pick_id, picks.c.file, picks.c.sequence).where(
                    tuple_(picks.c.camera, picks.c.pick_id).in_(keys)
                )
            )
        }
    new: list[PickIndexEntry] = []
    for e in valid:
        row = e.to_row()
        where = found.get((e.camera, e.pick_id))
        if where == (row["file"], row["sequence"]):
            report.already += 1
        elif where is not None:
            report.duplicates.append(str(DuplicatePick(e.camera, e.pick_id, row["file"])))
        else:
            found[(e.camera, e.pick_id)] = (row["file"], row["sequence"])
            new.append(e)
    if not new:
        return
    try:
        with engine.begin() as conn:
            conn.execute(insert(picks), [e.to_row() for e in new])
        report.inserted += len(new)
        return
    except DBAPIError as exc:
        if is_transient(exc) and not isinstance(exc, IntegrityError):
            raise
    except (ValueError, OverflowError, TypeError):
        pass
    for e in new:  # one row refused: the others still go in
        try:
            with engine.begin() as conn:
                conn.execute(insert(picks), [e.to_row()])
            report.inserted += 1
        except IntegrityError:
            report.duplicates.append(str(DuplicatePick(e.camera, e.pick_id, str(e.file))))
        except DBAPIError as exc:
            if is_transient(exc):
                raise
            report.problems.append(f"{e.file}: pick {e.pick_id!r} not indexed: {first_line(exc)}")
        except (ValueError, OverflowError, TypeError) as exc:
            report.problems.append(f"{e.file}: pick {e.pick_id!r} not indexed: {exc}")
