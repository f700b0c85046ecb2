"""The pick index in the registry DB: the sink the logger feeds, and a rebuild from the files.

:class:`PickIndex` is a ``PickLogger`` ``index_sink``: calling it only appends to an in-memory
queue (no I/O in the logger's writer thread, so ``log()`` is never slowed by the database); its
own thread inserts the entries in batches on its own engine. A database that is unreachable is
retried every ``retry_interval_s`` (the entries wait, up to ``max_pending``); an entry with a
value the index cannot hold (an id with a control character, a time past int64, a count past
int32: :func:`index_problem`) is never sent; a batch the database refuses for any other reason is
retried row by row, so one bad row never costs another; a second pick with an indexed (camera,
pick id) is a :class:`DuplicatePick`. Each is logged and counted, and the index thread survives
any error; the pick itself is in its MCAP file whatever happens, and :func:`reindex` rebuilds
the index from the files (:mod:`monitor.picklog.reindex`, e.g. after losing the database).

:meth:`PickIndex.files_removed` is the logger's ``removal_sink``: the rows of the files retention
deleted are marked (not deleted), in order with the inserts queued before (the same queue).
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from prometheus_client import CollectorRegistry, Counter, Gauge
from sqlalchemy import Engine, insert
from sqlalchemy.exc import DBAPIError, IntegrityError, InterfaceError, OperationalError

from monitor.picklog.errors import DuplicatePick
from monitor.picklog.pick_rows import (
    FileRemoval,
    PickIndexEntry,
    index_problem,
    mark_files_removed,
)
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks

__all__ = ["IndexErrorReason", "PickIndex", "PickIndexMetrics"]

log = logging.getLogger(__name__)


class IndexErrorReason(StrEnum):
    DUPLICATE = "duplicate"  # (camera, pick id) indexed already; the pick is in its file
    DB_UNAVAILABLE = "db_unavailable"  # connection failed: the batch is retried
    DB_ERROR = "db_error"  # any other database error: that row is not indexed
    INVALID_ROW = "invalid_row"  # a value the index cannot hold: the row is not sent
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
        self.marked = Counter(
            "calwatch_pick_index_rows_file_removed",
            "Index rows marked because retention deleted their file (the rows are kept).",
            registry=registry,
        )


@dataclass(frozen=True)
class _Removal:
    files: tuple[Path, ...]
    time_ns: int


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
        self._queue: deque[PickIndexEntry | _Removal] = deque()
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

    def files_removed(self, files: list[Path], time_ns: int) -> None:
        """Queue marking the rows of ``files`` as removed by retention at ``time_ns`` (never
        blocks on the database; retried like the inserts while it is unreachable)."""
        with self._cond:
            self._queue.append(_Removal(tuple(files), time_ns))
            self.metrics.pending.set(len(self._queue))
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
                work = self._take()
                self._inflight = 1 if isinstance(work, _Removal) else len(work)
            retry: list[PickIndexEntry | _Removal] = []
            if isinstance(work, _Removal):
                retry = self._mark(work)
            elif work:
                try:
                    retry = list(self._write(work))
                except Exception:  # last resort: the index thread outlives any batch
                    log.exception("pick index: %d entries not indexed", len(work))
                    self.metrics.errors.labels(IndexErrorReason.DB_ERROR).inc(len(work))
            with self._cond:
                if retry:
                    self._queue.extendleft(reversed(retry))
                self._inflight = 0
                self.metrics.pending.set(len(self._queue))
                self._cond.notify_all()
                if retry:
                    self._cond.wait_for(lambda: self._stop, self._retry)

    def _take(self) -> list[PickIndexEntry] | _Removal:
        """The next batch of entries, up to a removal; or that removal (``_cond`` held)."""
        if self._queue and isinstance(self._queue[0], _Removal):
            return self._queue.popleft()  # type: ignore[return-value]
        batch: list[PickIndexEntry] = []
        while self._queue and len(batch) < self._batch:
            head = self._queue[0]
            if isinstance(head, _Removal):
                break
            batch.append(head)
            self._queue.popleft()
        return batch

    def _mark(self, work: _Removal) -> list[PickIndexEntry | _Removal]:
        """Mark the rows of removed files; ``[work]`` to retry when the database is away."""
        try:
            with self.engine.begin() as conn:
                n = mark_files_removed(conn, work.files, work.time_ns, FileRemoval.RETENTION)
        except DBAPIError as exc:
            if is_transient(exc):
                self._unavailable(exc)
                return [work]
            self.metrics.errors.labels(IndexErrorReason.DB_ERROR).inc()
            log.error("pick index: rows of %d removed files not marked: %s", len(work.files), exc)
            return []
        self.metrics.marked.inc(n)
        log.info("pick index: marked %d rows of %d files removed by retention", n, len(work.files))
        return []

    def _write(self, batch: list[PickIndexEntry]) -> list[PickIndexEntry]:
        """Insert ``batch``; return the entries to retry (the database is unreachable)."""
        good = []
        for e in batch:
            problem = index_problem(e)
            if problem is None:
                good.append(e)
                continue
            self.metrics.errors.labels(IndexErrorReason.INVALID_ROW).inc()
            log.error(
                "pick index: pick %r of camera %r in %s not indexed: %s",
                e.pick_id,
                e.camera,
                e.file,
                problem,
            )
        if not good:
            return []
        try:
            conn = self.engine.connect()
        except DBAPIError as exc:
            self._unavailable(exc)
            return good
        with conn:
            try:
                with conn.begin():
                    conn.execute(insert(picks), [e.to_row() for e in good])
                self.metrics.indexed.inc(len(good))
                return []
            except DBAPIError as exc:
                if is_transient(exc) and not isinstance(exc, IntegrityError):
                    self._unavailable(exc)
                    return good
            except (ValueError, OverflowError, TypeError) as exc:  # the driver refused a value
                log.warning("pick index: batch refused (%s); inserting row by row", exc)
            # one row refused (a duplicate, a value the database cannot hold): row by row, so
            # that it costs no other row
            for n, e in enumerate(good):
                try:
                    with conn.begin():
                        conn.execute(insert(picks), [e.to_row()])
                    self.metrics.indexed.inc()
                except IntegrityError:
                    self.metrics.errors.labels(IndexErrorReason.DUPLICATE).inc()
                    dup = DuplicatePick(e.camera, e.pick_id, str(e.file))
                    log.error("pick index: %s", dup)
                except DBAPIError as exc:
                    if is_transient(exc):
                        self._unavailable(exc)
                        return good[n:]
                    self._db_error(exc, e)
                except (ValueError, OverflowError, TypeError) as exc:
                    self._db_error(exc, e)
        return []

    def _unavailable(self, exc: DBAPIError) -> None:
        self.metrics.errors.labels(IndexErrorReason.DB_UNAVAILABLE).inc()
        log.error("pick index: database unavailable (%s); retrying", first_line(exc))

    def _db_error(self, exc: BaseException, e: PickIndexEntry) -> None:
        self.metrics.errors.labels(IndexErrorReason.DB_ERROR).inc()
        log.error(
            "pick index: pick %r of camera %r not indexed (%s); the pick is in %s",
            e.pick_id,
            e.camera,
            first_line(exc),
            e.file,
        )


def is_transient(exc: DBAPIError) -> bool:
    """A lost connection or a locked SQLite file: worth retrying (not a schema problem)."""
    if exc.connection_invalidated or isinstance(exc, InterfaceError):
        return True
    return isinstance(exc, OperationalError) and "locked" in str(exc.orig)


def first_line(exc: BaseException) -> str:
    orig = getattr(exc, "orig", None)
    lines = str(orig or exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__
