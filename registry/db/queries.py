"""The registry's queries, built once with bind parameters (no per-call statement building:
that was most of an ``active_at`` lookup's time), and row -> model conversion."""

from __future__ import annotations

import hashlib
from typing import Any

from pydantic import ValidationError
from sqlalchemy import Row, bindparam, func, select
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.engine import Connection

from registry.artefacts import (
    Artefact,
    ArtefactKind,
    ArtefactVersion,
    Provenance,
    Status,
    StreamKey,
)
from registry.artefacts import describe_validation_error as describe
from registry.db.tables import events, streams, versions
from registry.errors import CorruptVersion, StreamNotFound, VersionNotFound
from registry.history import Action, Event

__all__ = [
    "active_row",
    "active_version",
    "check_hash",
    "ensure_stream",
    "event_rows",
    "find_stream_id",
    "key_from_row",
    "key_values",
    "last_event_id",
    "last_event_ns",
    "latest_version",
    "rejected_versions",
    "stream_id",
    "version_from_row",
    "version_row",
]

_KEY_COLS = ("kind", "camera", "lens", "part", "gripper")
_STREAM_ID = select(streams.c.id).where(
    *(getattr(streams.c, c) == bindparam(f"k_{c}") for c in _KEY_COLS)
)
_STREAM_ID_LOCKED = _STREAM_ID.with_for_update()
_LATEST = select(func.max(versions.c.version)).where(versions.c.stream_id == bindparam("sid"))
_ACTIVE_NOW = (
    select(events.c.to_version)
    .where(events.c.stream_id == bindparam("sid"))
    .order_by(events.c.at_ns.desc(), events.c.id.desc())
    .limit(1)
)
_ACTIVE_AT = (
    select(events.c.to_version)
    .where(events.c.stream_id == bindparam("sid"), events.c.at_ns <= bindparam("t"))
    .order_by(events.c.at_ns.desc(), events.c.id.desc())
    .limit(1)
)
_REJECTED = (
    select(versions.c.version)
    .where(versions.c.stream_id == bindparam("sid"), versions.c.gate_failures != "")
    .order_by(versions.c.version)
)
_LAST_EVENT = select(func.max(events.c.at_ns)).where(events.c.stream_id == bindparam("sid"))
_LAST_EVENT_ID = select(func.max(events.c.id))  # the primary key's index: one lookup
_VERSION = select(versions).where(
    versions.c.stream_id == bindparam("sid"), versions.c.version == bindparam("n")
)
# active_at in one round trip: the stream, the event at t, the version row and the active version
# now, as scalar subqueries (the forensic and metrics hot path).
_SID = _STREAM_ID.scalar_subquery()
_LAST_TO = (
    select(events.c.to_version)
    .where(events.c.stream_id == _SID)
    .order_by(events.c.at_ns.desc(), events.c.id.desc())
    .limit(1)
)
_TO_NOW = _LAST_TO.scalar_subquery()
_TO_AT = _LAST_TO.where(events.c.at_ns <= bindparam("t")).scalar_subquery()
_ACTIVE_ROW_AT = select(versions, _TO_NOW.label("active_now")).where(
    versions.c.stream_id == _SID, versions.c.version == _TO_AT
)
_ACTIVE_ROW_NOW = select(versions, _TO_NOW.label("active_now")).where(
    versions.c.stream_id == _SID, versions.c.version == _TO_NOW
)

_EVENTS = (
    select(events)
    .where(events.c.stream_id == bindparam("sid"))
    .order_by(events.c.at_ns, events.c.id)
)


def key_values(key: StreamKey) -> dict[str, str]:
    """Column values of a stream key (absent part/gripper stored as ``''``)."""
    return {
        "kind": key.kind.value,
        "camera": key.camera,
        "lens": key.lens,
        "part": key.part or "",
        "gripper": key.gripper or "",
    }


def key_from_row(row: Row[Any]) -> StreamKey:
    return StreamKey(
        kind=ArtefactKind(row.kind),
        camera=row.camera,
        lens=row.lens,
        part=row.part or None,
        gripper=row.gripper or None,
    )


def find_stream_id(conn: Connection, key: StreamKey, *, lock: bool = False) -> int | None:
    """The stream's id or ``None`` (``FOR UPDATE`` with ``lock`` on PostgreSQL)."""
    params = {f"k_{c}": v for c, v in key_values(key).items()}
    sid = conn.execute(_STREAM_ID_LOCKED if lock else _STREAM_ID, params).scalar_one_or_none()
    return None if sid is None else int(sid)


def stream_id(conn: Connection, key: StreamKey, *, lock: bool = False) -> int:
    """The stream's id; raises :class:`StreamNotFound`."""
    sid = find_stream_id(conn, key, lock=lock)
    if sid is None:
        raise StreamNotFound(str(key))
    return sid


def ensure_stream(conn: Connection, key: StreamKey, now_ns: int) -> int:
    """Create the stream if absent (race-free on both engines) and lock it.

    SQLite refuses any insert of an existing key (the no-REPLACE trigger of revision 0005), so
    the stream is looked up first; the write transaction (``BEGIN IMMEDIATE``) keeps another
    writer out between the lookup and the insert. PostgreSQL has no such trigger and two writers
    may race: ``ON CONFLICT DO NOTHING`` settles it.
    """
    if conn.dialect.name == "postgresql":
        ins = pg_insert(streams).values(**key_values(key), created_ns=now_ns)
        conn.execute(ins.on_conflict_do_nothing())
    elif find_stream_id(conn, key) is None:
        conn.execute(streams.insert().values(**key_values(key), created_ns=now_ns))
    return stream_id(conn, key, lock=True)


def active_row(conn: Connection, key: StreamKey, t_ns: int | None) -> Row[Any] | None:
    """The version row active at ``t_ns`` (``None`` = now) plus ``active_now``, in one query;
    ``None`` when nothing was active then (the caller tells a missing stream apart)."""
    params: dict[str, Any] = {f"k_{c}": v for c, v in key_values(key).items()}
    if t_ns is None:
        return conn.execute(_ACTIVE_ROW_NOW, params).one_or_none()
    return conn.execute(_ACTIVE_ROW_AT, {**params, "t": t_ns}).one_or_none()


def latest_version(conn: Connection, sid: int) -> int:
    return int(conn.execute(_LATEST, {"sid": sid}).scalar_one() or 0)


def active_version(conn: Connection, sid: int, t_ns: int | None) -> int | None:
    """The active version at ``t_ns`` (``None`` = now): the last event's ``to_version``."""
    if t_ns is None:
        value = conn.execute(_ACTIVE_NOW, {"sid": sid}).scalar_one_or_none()
    else:
        value = conn.execute(_ACTIVE_AT, {"sid": sid, "t": t_ns}).scalar_one_or_none()
    return None if value is None else int(value)


def rejected_versions(conn: Connection, sid: int) -> list[int]:
    """Versions that failed a gate at registration (whether or not later forced active)."""
    return [int(v) for v in conn.execute(_REJECTED, {"sid": sid}).scalars()]


def last_event_ns(conn: Connection, sid: int) -> int | None:
    value = conn.execute(_LAST_EVENT, {"sid": sid}).scalar_one()
    return None if value is None else int(value)


def last_event_id(conn: Connection) -> int | None:
    """The id of the newest event of any stream (``None``: no event yet)."""
    value = conn.execute(_LAST_EVENT_ID).scalar_one()
    return None if value is None else int(value)


def version_row(conn: Connection, sid: int, key: StreamKey, number: int) -> Row[Any]:
    """The stored row of version ``number``, its content hash verified (:func:`check_hash`)."""
    row = conn.execute(_VERSION, {"sid": sid, "n": number}).one_or_none()
    if row is None:
        raise VersionNotFound(str(key), number, latest_version(conn, sid))
    check_hash(key, row.version, row.content_hash, row.body)
    return row


def check_hash(key: StreamKey, version: int, content_hash: str, body: str) -> None:
    """Raise :class:`CorruptVersion` unless ``body`` of stream ``key``'s ``version`` hashes to
    its stored ``content_hash``.

    The hash covers the stored text itself (``body`` is the canonical JSON the hash was taken
    of at registration), so any change to it is caught, and a model that gained a field since
    does not make an old, intact row look corrupt."""
    digest = "sha256:" + hashlib.sha256(body.encode("utf-8")).hexdigest()
    if digest != content_hash:
        raise CorruptVersion(
            str(key), version, f"its content hashes to {digest}, not its {content_hash}"
        )


def version_from_row(row: Row[Any], active: int | None, key: StreamKey) -> ArtefactVersion:
    """The stored version of stream ``key``, with its status given the stream's ``active``
    version now. Verified: the body matches its content hash and belongs to ``key``
    (:class:`CorruptVersion` otherwise), so a row changed outside calwatch is never served."""
    check_hash(key, row.version, row.content_hash, row.body)
    try:
        artefact = Artefact.model_validate_json(row.body)
    except ValidationError as exc:
        raise CorruptVersion(
            str(key), row.version, f"its body is not a valid artefact ({describe(exc)})"
        ) from exc
    if artefact.key != key:
        raise CorruptVersion(str(key), row.version, f"its content is of another {artefact.key}")
    failures = tuple(row.gate_failures.split("; ")) if row.gate_failures else ()
    if row.version == active:
        status = Status.ACTIVE
    else:
        status = Status.REJECTED if failures else Status.INACTIVE
    return ArtefactVersion(
        artefact=artefact,
        version=row.version,
        content_hash=row.content_hash,
        provenance=Provenance(
            author=row.author,
            reason=row.reason,
            created_ns=row.created_ns,
            software_version=row.software_version,
            opencv_version=row.opencv_version,
            dataset_hash=row.dataset_hash,
        ),
        status=status,
        gate_failures=failures,
    )


def event_rows(conn: Connection, sid: int, key: StreamKey) -> list[Event]:
    """Every event of the stream, oldest first."""
    return [
        Event(
            key=key,
            action=Action(r.action),
            version=r.version,
            from_version=r.from_version,
            to_version=r.to_version,
            forced=r.forced,
            author=r.author,
            reason=r.reason,
            at_ns=r.at_ns,
        )
        for r in conn.execute(_EVENTS, {"sid": sid})
    ]
