"""The pick index's rows: the one row type (:class:`PickIndexEntry`) and every query on ``picks``.

The logger makes an entry for each written pick, :class:`~monitor.picklog.index.PickIndex` and
:func:`~monitor.picklog.reindex.reindex` insert them, review reads them back. A row outlives its
file: when retention deletes the file (or `review reindex` finds it gone) the row is marked
(``file_removed_ns``, ``file_removed_by``), so review can still say what the pick was and why its
file is not there.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, Engine, Select, select, update

from monitor.picklog.errors import AmbiguousPick, PickNotFound
from monitor.picklog.record import INT32_MAX, id_problem, time_problem
from registry.db.engine import unavailable
from registry.db.monitor_tables import picks

__all__ = [
    "FileRemoval",
    "PickIndexEntry",
    "index_problem",
    "indexed_files",
    "list_picks",
    "lookup_pick",
    "mark_files_removed",
    "recent_pick_keys",
    "unmark_files",
]

MAX_FILE_CHARS = 512  # picks.file is VARCHAR(512)


class FileRemoval(StrEnum):
    """Why a row's file is gone."""

    RETENTION = "retention"  # the pick log's retention deleted it
    MISSING = "missing"  # `review reindex` found it gone (deleted or moved by someone else)


@dataclass(frozen=True)
class PickIndexEntry:
    """One row of the pick index: where a written pick is.

    ``time_ns``: capture time, ns UTC; ``file``: the finished (``.mcap``) path of its file;
    ``sequence``: the MCAP message sequence of the pick's messages there;
    ``reprojection_rms_px``: ``None`` when the vision app gave none; ``file_removed_ns`` /
    ``file_removed_by``: when and why the file is gone (``None`` while it is there)."""

    pick_id: str
    camera: str
    time_ns: int
    outcome: str
    inliers: int | None
    file: Path
    sequence: int
    reprojection_rms_px: float | None = None
    file_removed_ns: int | None = None
    file_removed_by: FileRemoval | None = None

    @classmethod
    def from_row(cls, r: Any) -> PickIndexEntry:
        by = r.file_removed_by
        return cls(
            r.pick_id,
            r.camera,
            int(r.time_ns),
            r.outcome,
            r.inliers,
            Path(r.file),
            int(r.sequence),
            r.reprojection_rms_px,
            None if r.file_removed_ns is None else int(r.file_removed_ns),
            None if by is None else FileRemoval(by),
        )

    def to_row(self) -> dict[str, Any]:
        """The values to insert (the file as an absolute path)."""
        return {
            "pick_id": self.pick_id,
            "camera": self.camera,
            "time_ns": self.time_ns,
            "outcome": self.outcome,
            "inliers": self.inliers,
            "reprojection_rms_px": self.reprojection_rms_px,
            "file": str(self.file.absolute()),
            "sequence": self.sequence,
            "file_removed_ns": self.file_removed_ns,
            "file_removed_by": None if self.file_removed_by is None else self.file_removed_by.value,
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (review's ``--json``)."""
        return self.to_row() | {"file": str(self.file)}


def index_problem(e: PickIndexEntry) -> str | None:
    """Why the index cannot hold ``e`` (ids with control characters or too long, a time out of
    int64, inliers or sequence out of int32, a non-finite rms), or ``None``."""
    for name, value in (("pick_id", e.pick_id), ("camera", e.camera)):
        problem = id_problem(name, value)
        if problem is not None:
            return problem
    problem = time_problem("time_ns", e.time_ns)
    if problem is not None:
        return problem
    for name, n in (("inliers", e.inliers), ("sequence", e.sequence)):
        if not isinstance(n, int) or isinstance(n, bool) or not 0 <= n <= INT32_MAX:
            return f"{name} {n!r} is out of range: expected an int in [0, {INT32_MAX}]"
    rms = e.reprojection_rms_px
    if rms is not None and not math.isfinite(rms):
        return f"reprojection_rms_px {rms!r} is not finite"
    if len(str(e.file.absolute())) > MAX_FILE_CHARS:
        return f"file path longer than {MAX_FILE_CHARS} characters"
    return None


def _select() -> Select[Any]:
    return select(
        picks.c.pick_id,
        picks.c.camera,
        picks.c.time_ns,
        picks.c.outcome,
        picks.c.inliers,
        picks.c.reprojection_rms_px,
        picks.c.file,
        picks.c.sequence,
        picks.c.file_removed_ns,
        picks.c.file_removed_by,
    )


def lookup_pick(engine: Engine, pick_id: str, camera: str | None = None) -> PickIndexEntry:
    """The index row of ``pick_id`` (on ``camera``).

    Raises :class:`PickNotFound` or :class:`AmbiguousPick` (several cameras, none given)."""
    query = _select().where(picks.c.pick_id == pick_id)
    if camera is not None:
        query = query.where(picks.c.camera == camera)
    with unavailable(engine), engine.connect() as conn:
        rows = conn.execute(query.limit(10)).all()
    if not rows:
        where = "in the pick index" + (f" for camera {camera!r}" if camera else "")
        raise PickNotFound(pick_id, where + " (a lost index is rebuilt by `review reindex`)")
    if len(rows) > 1:
        raise AmbiguousPick(pick_id, sorted(r.camera for r in rows))
    return PickIndexEntry.from_row(rows[0])


def list_picks(
    engine: Engine,
    *,
    since_ns: int | None = None,
    until_ns: int | None = None,
    camera: str | None = None,
    outcome: str | None = None,
    max_inliers: int | None = None,
    limit: int | None = None,
) -> list[PickIndexEntry]:
    """Index rows with capture time in ``[since_ns, until_ns)``, oldest first (a range scan of
    ``ix_picks_time`` / ``ix_picks_camera_time``)."""
    query = _select()
    if since_ns is not None:
        query = query.where(picks.c.time_ns >= since_ns)
    if until_ns is not None:
        query = query.where(picks.c.time_ns < until_ns)
    if camera is not None:
        query = query.where(picks.c.camera == camera)
    if outcome is not None:
        query = query.where(picks.c.outcome == outcome)
    if max_inliers is not None:
        query = query.where(picks.c.inliers <= max_inliers)
    query = query.order_by(picks.c.time_ns, picks.c.camera, picks.c.pick_id)
    if limit is not None:
        query = query.limit(limit)
    with unavailable(engine), engine.connect() as conn:
        return [PickIndexEntry.from_row(r) for r in conn.execute(query)]


def recent_pick_keys(engine: Engine, limit: int) -> list[tuple[str, str]]:
    """(camera, pick id) of the ``limit`` latest picks in the index, oldest first."""
    query = (
        select(picks.c.camera, picks.c.pick_id, picks.c.time_ns)
        .order_by(picks.c.time_ns.desc(), picks.c.id.desc())
        .limit(limit)
    )
    with engine.connect() as conn:
        return [(r.camera, r.pick_id) for r in reversed(conn.execute(query).all())]


def mark_files_removed(
    conn: Connection, files: Iterable[Path], time_ns: int, by: FileRemoval
) -> int:
    """Mark the rows of ``files`` (finished paths) as removed at ``time_ns``; rows marked
    already keep their first mark. Returns how many rows were marked."""
    names = [str(Path(f).absolute()) for f in files]
    n = 0
    for i in range(0, len(names), 500):
        result = conn.execute(
            update(picks)
            .where(picks.c.file.in_(names[i : i + 500]), picks.c.file_removed_ns.is_(None))
            .values(file_removed_ns=time_ns, file_removed_by=by.value)
        )
        n += result.rowcount
    return n


def unmark_files(conn: Connection, files: Sequence[Path]) -> int:
    """Clear the mark of the rows of ``files`` (they are there again: restored from a backup)."""
    names = [str(Path(f).absolute()) for f in files]
    n = 0
    for i in range(0, len(names), 500):
        result = conn.execute(
            update(picks)
            .where(picks.c.file.in_(names[i : i + 500]), picks.c.file_removed_ns.is_not(None))
            .values(file_removed_ns=None, file_removed_by=None)
        )
        n += result.rowcount
    return n


def indexed_files(conn: Connection, directory: Path) -> dict[Path, bool]:
    """Every file the index names under ``directory`` -> whether its rows are marked removed."""
    prefix = str(directory.absolute()).rstrip("/") + "/"
    query = (
        select(picks.c.file, picks.c.file_removed_ns.is_not(None).label("removed"))
        .where(picks.c.file.startswith(prefix, autoescape=True))
        .distinct()
    )
    out: dict[Path, bool] = {}
    for r in conn.execute(query):
        out[Path(r.file)] = out.get(Path(r.file), False) or bool(r.removed)
    return out
