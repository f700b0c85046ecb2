"""The pick index in the registry DB: the sink the logger feeds, and a rebuild from the files.

:class:`PickIndex` is a ``PickLogger`` ``index_sink``: calling it only appends to an in-memory
queue (no I/O in the logger's writer thread, so ``log()`` is never slowed by the database); its
own thread inserts the entries in batches on its own engine. A database that is unreachable is
retried every ``retry_interval_s`` (the entries wait, up to ``max_pending``); any other database
error drops the batch from the index; a second pick with an indexed (camera, pick id) is a
:class:`DuplicatePick`. Each is logged and counted; the pick itself is in its MCAP file whatever
happens, and :func:`reindex` rebuilds the index from the files (e.g. after losing the database).
"""

from __future__ import annotations

import json
import logging
import struct
import threading
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, SeekingReader
from prometheus_client import CollectorRegistry, Counter, Gauge
from pydantic import ValidationError
from sqlalchemy import Engine, insert, select, tuple_
from sqlalchemy.exc import DBAPIError, IntegrityError, InterfaceError, OperationalError

from monitor.picklog.errors import CorruptMcapFile, DuplicatePick
from monitor.picklog.logger import PickIndexEntry
from monitor.picklog.pickfile import ACTIVE_SUFFIX, finished_name
from monitor.picklog.reader import has_trailing_magic
from monitor.picklog.record import PickRecord
from monitor.picklog.schemas import Topics
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks

__all__ = ["IndexErrorReason", "PickIndex", "PickIndexMetrics", "ReindexReport", "reindex"]

log = logging.getLogger(__name__)


class IndexErrorReason(StrEnum):
    DUPLICATE = "duplicate"  # (camera, pick id) indexed already; the pick is in its file
    DB_UNAVAILABLE = "db_unavailable"  # connection failed: the batch is retried
    DB_ERROR = "db_error"  # any other database error: the batch is not indexed
    OVERFLOW = "overflow"  # more than max_pending entries waiting: the entry is not indexed


class PickIndexMetrics:
    def __init__(self, registry: CollectorRegistry) -> None:
        self.indexed = Counter(
            "calwatch_pick_index_rows", "Picks written to the pick index.", registry=registry
        )
        self.errors = Counter(
            "calwatch_pick_index_errors",
            "Pick-index failures (the picks stay in their MCAP files).",
            ["reason"],
            registry=registry,
        )
        self.pending = Gauge(
            "calwatch_pick_index_pending", "Entries waiting to be indexed.", registry=registry
        )


def _row(e: PickIndexEntry) -> dict[str, Any]:
    return {
        "pick_id": e.pick_id,
        "camera": e.camera_serial,
        "time_ns": e.time_ns,
        "outcome": e.outcome,
        "inliers": e.inliers,
        "reprojection_rms_px": e.reprojection_rms_px,
        "file": str(Path(e.path).absolute()),
        "sequence": e.sequence,
    }


class PickIndex:
    """Batched writer of :class:`PickIndexEntry` rows; call it as the logger's ``index_sink``.

    ``db``: a URL (an engine of its own is made and disposed) or an engine. A context manager;
    :meth:`close` indexes what is pending (bounded by ``close_timeout_s``) and stops: close the
    logger first (it calls the sink until its queue is drained).
    """

    def __init__(
        self,
        db: str | Engine,
        *,
        registry: CollectorRegistry,
        batch_size: int = 500,
        flush_interval_s: float = 0.2,
        retry_interval_s: float = 2.0,
        max_pending: int = 100_000,
        close_timeout_s: float = 10.0,
    ) -> None:
        self._owns = isinstance(db, str)
        self.engine = make_engine(db) if isinstance(db, str) else db
        self.metrics = PickIndexMetrics(registry)
        self._batch = batch_size
        self._interval = flush_interval_s
        self._retry = retry_interval_s
        self._max = max_pending
        self._close_timeout = close_timeout_s
        self._cond = threading.Condition()
        self._queue: deque[PickIndexEntry] = deque()
        self._inflight = 0
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="pick-index", daemon=True)
        self._thread.start()

    def __call__(self, entry: PickIndexEntry) -> None:
        """Queue ``entry`` (never blocks on the database)."""
        with self._cond:
            if len(self._queue) >= self._max:
                self.metrics.errors.labels(IndexErrorReason.OVERFLOW).inc()
                return
            self._queue.append(entry)
            self.metrics.pending.set(len(self._queue))
            if len(self._queue) >= self._batch:
                self._cond.notify()

    def flush(self, timeout_s: float = 10.0) -> bool:
        """Wait until every queued entry was attempted; ``False`` on timeout."""
        with self._cond:
            self._cond.notify()
            return self._cond.wait_for(lambda: not self._queue and not self._inflight, timeout_s)

    def close(self) -> None:
        """Index what is pending (up to ``close_timeout_s``), stop the thread, free the engine."""
        self.flush(self._close_timeout)
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join()
        if self._owns:
            self.engine.dispose()

    def __enter__(self) -> PickIndex:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the index thread ---------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            with self._cond:
                if not self._queue and not self._stop:
                    self._cond.wait(self._interval)
                if self._stop:
                    return
                n = min(self._batch, len(self._queue))
                batch = [self._queue.popleft() for _ in range(n)]
                self._inflight = n
            retry = False
            if batch:
                retry = not self._write(batch)
            with self._cond:
                if retry:
                    self._queue.extendleft(reversed(batch))
                self._inflight = 0
                self.metrics.pending.set(len(self._queue))
                self._cond.notify_all()
                if retry:
                    self._cond.wait_for(lambda: self._stop, self._retry)

    def _write(self, batch: list[PickIndexEntry]) -> bool:
        """Insert ``batch``; ``False`` when the database is unreachable (retry later)."""
        try:
            conn = self.engine.connect()
        except DBAPIError as exc:
            return self._unavailable(exc)
        with conn:
            try:
                with conn.begin():
                    conn.execute(insert(picks), [_row(e) for e in batch])
                self.metrics.indexed.inc(len(batch))
                return True
            except IntegrityError:
                pass  # a duplicate somewhere in the batch: find it row by row
            except DBAPIError as exc:
                if _transient(exc):
                    return self._unavailable(exc)
                self._db_error(exc, len(batch))
                return True
            for e in batch:
                try:
                    with conn.begin():
                        conn.execute(insert(picks), [_row(e)])
                    self.metrics.indexed.inc()
                except IntegrityError:
                    self.metrics.errors.labels(IndexErrorReason.DUPLICATE).inc()
                    dup = DuplicatePick(e.camera_serial, e.pick_id, str(e.path))
                    log.error("pick index: %s", dup)
                except DBAPIError as exc:
                    self._db_error(exc, 1)
        return True

    def _unavailable(self, exc: DBAPIError) -> bool:
        self.metrics.errors.labels(IndexErrorReason.DB_UNAVAILABLE).inc()
        log.error("pick index: database unavailable (%s); retrying", _first_line(exc))
        return False

    def _db_error(self, exc: DBAPIError, n: int) -> None:
        self.metrics.errors.labels(IndexErrorReason.DB_ERROR).inc(n)
        log.error(
            "pick index: %d entries not indexed (%s); `calwatch review reindex` rebuilds them",
            n,
            _first_line(exc),
        )


def _transient(exc: DBAPIError) -> bool:
    """A lost connection or a locked SQLite file: worth retrying (not a schema problem)."""
    if exc.connection_invalidated or isinstance(exc, InterfaceError):
        return True
    return isinstance(exc, OperationalError) and "locked" in str(exc.orig)


def _first_line(exc: BaseException) -> str:
    orig = getattr(exc, "orig", None)
    lines = str(orig or exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


# -- rebuilding from the files ------------------------------------------------------------------


@dataclass
class ReindexReport:
    """What :func:`reindex` found: files read, picks seen, rows added, and what was wrong."""

    files: int = 0
    picks: int = 0
    inserted: int = 0
    already: int = 0
    duplicates: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "files": self.files,
            "picks": self.picks,
            "inserted": self.inserted,
            "already_indexed": self.already,
            "duplicates": list(self.duplicates),
            "problems": list(self.problems),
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
            r.pick_id,
            r.camera_serial,
            r.time_ns,
            r.outcome.value,
            r.inliers,
            final.absolute(),
            seq,
            r.reprojection_rms_px,
        )


def reindex(engine: Engine, directory: str | Path, *, batch_size: int = 500) -> ReindexReport:
    """Add to the index every pick of the pick-log files in ``directory`` it does not hold.

    Idempotent: a pick indexed at the same file and sequence is counted as ``already``; the same
    (camera, pick id) elsewhere is a duplicate (listed, not indexed). Unreadable files are listed
    in ``problems`` and skipped.
    """
    d = Path(directory)
    return reindex_files(
        engine, sorted([*d.glob("*.mcap"), *d.glob("*" + ACTIVE_SUFFIX)]), batch_size=batch_size
    )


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


def recent_pick_keys(engine: Engine, limit: int) -> list[tuple[str, str]]:
    """(camera, pick id) of the ``limit`` latest picks in the index, oldest first."""
    query = (
        select(picks.c.camera, picks.c.pick_id, picks.c.time_ns)
        .order_by(picks.c.time_ns.desc(), picks.c.id.desc())
        .limit(limit)
    )
    with engine.connect() as conn:
        return [(r.camera, r.pick_id) for r in reversed(conn.execute(query).all())]


def _reindex_batch(engine: Engine, batch: Sequence[PickIndexEntry], report: ReindexReport) -> None:
    keys = [(e.camera_serial, e.pick_id) for e in batch]
    with engine.begin() as conn:
        found = {
            (r.camera, r.pick_id): (r.file, r.sequence)
            for r in conn.execute(
                select(picks.c.camera, picks.c.pick_id, picks.c.file, picks.c.sequence).where(
                    tuple_(picks.c.camera, picks.c.pick_id).in_(keys)
                )
            )
        }
        new: list[dict[str, Any]] = []
        for e in batch:
            row = _row(e)
            where = found.get((e.camera_serial, e.pick_id))
            if where == (row["file"], row["sequence"]):
                report.already += 1
            elif where is not None:
                report.duplicates.append(
                    str(DuplicatePick(e.camera_serial, e.pick_id, row["file"]))
                )
            else:
                found[(e.camera_serial, e.pick_id)] = (row["file"], row["sequence"])
                new.append(row)
        if new:
            conn.execute(insert(picks), new)
        report.inserted += len(new)
