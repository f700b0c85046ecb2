"""The Registry API: register, activate, roll back, and ask what was active when.

Versions are immutable and numbered per stream; every change of the active pointer is an
append-only event (register, activate, rollback) and the active version at any time is read from
the events, never from a mutable pointer, so ``active_at(key, t_ns)`` answers forensic questions
with the same code as ``active(key)``. Nothing is updated or deleted.

Writes run in one transaction each (SQLite ``BEGIN IMMEDIATE``; PostgreSQL locks the stream row),
so two processes registering into one stream get versions N and N+1, never a duplicate.
The flags derived on read (stale, unmeasured, provisional) and the status lines are in
:mod:`registry.version_flags`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import Engine, select
from sqlalchemy.engine import Connection

from registry.artefacts import (
    Artefact,
    ArtefactKind,
    ArtefactVersion,
    StreamKey,
    canonical_json,
)
from registry.db import queries as q
from registry.db.engine import WRITE_OPTION, make_engine, unavailable
from registry.db.migrate import check_schema
from registry.db.tables import events, streams, versions
from registry.errors import (
    AcceptanceGateFailed,
    AlreadyActive,
    ForceWithoutReason,
    InvalidInput,
    NothingToRollBack,
    StreamNotFound,
)
from registry.gates import GateThresholds, evaluate_gates
from registry.history import Action, Event, RegisterResult, rollback_target
from registry.provenance import default_author, opencv_version, software_version
from registry.version_flags import is_confirmed, is_provisional

__all__ = ["Registry"]

log = logging.getLogger(__name__)


class Registry:
    """The versioned calibration registry over one SQLAlchemy engine (SQLite or PostgreSQL).

    ``clock`` returns int nanoseconds since the Unix epoch UTC; ``author`` defaults to the OS
    user. Use :meth:`open` to build one from a URL with the schema checked.
    """

    def __init__(
        self,
        engine: Engine,
        *,
        gates: GateThresholds | None = None,
        clock: Callable[[], int] = time.time_ns,
        author: str | None = None,
    ) -> None:
        self.engine = engine
        self.gates = gates or GateThresholds()
        self._clock = clock
        self._author = author
        self._owns_engine = False

    @classmethod
    def open(cls, url: str, **kwargs: Any) -> Registry:
        """Open ``url``; raise :class:`~registry.errors.SchemaMismatch` unless migrated to head."""
        engine = make_engine(url)
        try:
            check_schema(engine)
        except BaseException:
            engine.dispose()
            raise
        reg = cls(engine, **kwargs)
        reg._owns_engine = True
        return reg

    def close(self) -> None:
        if self._owns_engine:
            self.engine.dispose()

    def __enter__(self) -> Registry:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ transactions

    @contextmanager
    def _write(self) -> Iterator[Connection]:
        with unavailable(self.engine), self.engine.connect() as conn:
            conn.execution_options(**{WRITE_OPTION: True})
            with conn.begin():
                yield conn

    @contextmanager
    def _read(self) -> Iterator[Connection]:
        with unavailable(self.engine), self.engine.connect() as conn, conn.begin():
            yield conn

    # ------------------------------------------------------------ writes

    def register(
        self,
        artefact: Artefact,
        *,
        reason: str | None = None,
        author: str | None = None,
        activate: bool = True,
        force: bool = False,
        dataset_hash: str | None = None,
        software: str | None = None,
        opencv: str | None = None,
    ) -> RegisterResult:
        """Store ``artefact`` as the stream's next version and (by default) activate it.

        Residuals are mandatory (:class:`~registry.errors.MissingResiduals`). A version that
        fails a gate is stored with status rejected and not activated, unless ``force`` (which
        needs a ``reason``). Lineage versions must exist. Commands and services register
        through :func:`registry.registration.register_solution`, which applies the policy
        (diagnostics, reasons, lineage defaults) first.
        """
        report = evaluate_gates(artefact, self.gates)
        if force and not (reason and reason.strip()):
            raise ForceWithoutReason
        key = artefact.key
        body = canonical_json(artefact.model_dump(mode="json"))
        with self._write() as conn:
            self._check_lineage(conn, artefact)
            sid = q.ensure_stream(conn, key, self._clock())
            latest = q.latest_version(conn, sid)
            active = q.active_version(conn, sid, None)
            number = latest + 1
            at = self._event_time(conn, sid)
            activated = activate and (report.passed or force)
            conn.execute(
                versions.insert().values(
                    stream_id=sid,
                    version=number,
                    content_hash=artefact.content_hash(),
                    gate_failures="; ".join(report.failures),
                    author=author or self._default_author(),
                    reason=reason or "registered",
                    created_ns=at,
                    software_version=software or software_version(),
                    opencv_version=opencv or opencv_version(),
                    dataset_hash=dataset_hash,
                    lineage_intrinsics_version=artefact.lineage.intrinsics_version,
                    lineage_hand_eye_version=artefact.lineage.hand_eye_version,
                    body=body,
                )
            )
            event = self._append_event(
                conn,
                sid,
                key,
                Action.REGISTER,
                number,
                active,
                number if activated else active,
                forced=activated and not report.passed,
                author=author,
                reason=reason or "registered",
                at=at,
            )
            stored = self._version(conn, sid, key, number, number if activated else active)
        log.info("registered %s version %d (%s)", key, number, report.grade)
        return RegisterResult(version=stored, event=event, report=report, activated=activated)

    def activate(
        self,
        key: StreamKey,
        version: int,
        *,
        reason: str,
        author: str | None = None,
        force: bool = False,
    ) -> Event:
        """Make ``version`` the active one; a rejected version needs ``force``."""
        self._need_reason(reason)
        with self._write() as conn:
            sid = q.stream_id(conn, key, lock=True)
            row = q.version_row(conn, sid, key, version)
            active = q.active_version(conn, sid, None)
            if active == version:
                current = q.version_from_row(row, active, key)
                if is_provisional(current) and not is_confirmed(
                    q.event_rows(conn, sid, key), version
                ):
                    # Activating the active provisional X is its explicit confirmation.
                    return self._append_confirm(conn, sid, key, version, author, reason)
                raise AlreadyActive(str(key), version)
            if row.gate_failures and not force:
                raise AcceptanceGateFailed(
                    str(key), version, row.gate_failures.split("; "), "pass --force with a --reason"
                )
            return self._append_event(
                conn,
                sid,
                key,
                Action.ACTIVATE,
                version,
                active,
                version,
                forced=bool(row.gate_failures),
                author=author,
                reason=reason,
                at=self._event_time(conn, sid),
            )

    def rollback(
        self, key: StreamKey, *, reason: str, to: int | None = None, author: str | None = None
    ) -> Event:
        """Go back to the previously active version (or ``to``); itself an event."""
        self._need_reason(reason)
        with self._write() as conn:
            sid = q.stream_id(conn, key, lock=True)
            past = q.event_rows(conn, sid, key)
            active = past[-1].to_version if past else None
            if to is not None:
                row = q.version_row(conn, sid, key, to)
                if to == active:
                    raise AlreadyActive(str(key), to)
                ever_active = any(e.to_version == to for e in past)
                if row.gate_failures and not ever_active:
                    raise AcceptanceGateFailed(
                        str(key), to, row.gate_failures.split("; "), "use activate --force"
                    )
                target = to
            else:
                found = rollback_target(past)
                if found is None:
                    raise NothingToRollBack(str(key), active)
                target = found
            return self._append_event(
                conn,
                sid,
                key,
                Action.ROLLBACK,
                target,
                active,
                target,
                forced=False,
                author=author,
                reason=reason,
                at=self._event_time(conn, sid),
            )

    # ------------------------------------------------------------ reads

    def get(self, key: StreamKey, version: int | None = None) -> ArtefactVersion:
        """``version`` of the stream; by default the active one, else the latest."""
        with self._read() as conn:
            sid = q.stream_id(conn, key)
            active = q.active_version(conn, sid, None)
            number = version or active or q.latest_version(conn, sid)
            return self._version(conn, sid, key, number, active)

    def versions(self, key: StreamKey) -> list[ArtefactVersion]:
        """Every version of the stream, oldest first, with its current status."""
        with self._read() as conn:
            sid = q.stream_id(conn, key)
            active = q.active_version(conn, sid, None)
            rows = conn.execute(
                select(versions).where(versions.c.stream_id == sid).order_by(versions.c.version)
            ).all()
            return [q.version_from_row(r, active, key) for r in rows]

    def history(self, key: StreamKey) -> list[Event]:
        """Every event of the stream, oldest first (after checking every version's content
        hash: a history whose versions were changed is not shown as if intact)."""
        with self._read() as conn:
            sid = q.stream_id(conn, key)
            for row in conn.execute(
                select(versions.c.version, versions.c.content_hash, versions.c.body).where(
                    versions.c.stream_id == sid
                )
            ):
                q.check_hash(key, row.version, row.content_hash, row.body)
            return q.event_rows(conn, sid, key)

    def active(self, key: StreamKey, *, missing_ok: bool = False) -> ArtefactVersion | None:
        """The version active now (``None`` when none is); an unknown stream raises
        :class:`StreamNotFound`, or gives ``None`` with ``missing_ok``."""
        return self.active_at(key, None, missing_ok=missing_ok)

    def active_at(
        self, key: StreamKey, t_ns: int | None, *, missing_ok: bool = False
    ) -> ArtefactVersion | None:
        """The version active at ``t_ns`` (int ns UTC; ``None`` = now), from the events; an
        unknown stream raises :class:`StreamNotFound`, or gives ``None`` with ``missing_ok``."""
        with self._read() as conn:
            row = q.active_row(conn, key, t_ns)
            if row is None:
                if not missing_ok:
                    q.stream_id(conn, key)  # StreamNotFound, or nothing was active then
                return None
            return q.version_from_row(row, row.active_now, key)

    def active_set_at(
        self, camera: str, t_ns: int | None = None, *, missing_ok: bool = False
    ) -> list[ArtefactVersion]:
        """Every stream of ``camera`` with the version active at ``t_ns`` (streams without one
        are left out). An unknown camera raises :class:`StreamNotFound`, or gives ``[]`` with
        ``missing_ok``."""
        found = [k for k in self.streams(camera=camera)]
        if not found:
            if missing_ok:
                return []
            raise StreamNotFound(f"camera {camera}")
        out = [self.active_at(k, t_ns) for k in found]
        return [v for v in out if v is not None]

    def last_event_id(self) -> int | None:
        """The id of the newest event of any stream (``None`` before the first): it moves on
        every register, activate, rollback and confirm, so a cache of active versions compares
        it to know whether to reload (one lookup in the primary key's index)."""
        with self._read() as conn:
            return q.last_event_id(conn)

    def streams(
        self, *, camera: str | None = None, kind: ArtefactKind | None = None
    ) -> list[StreamKey]:
        query = select(streams).order_by(
            streams.c.camera, streams.c.lens, streams.c.kind, streams.c.part, streams.c.gripper
        )
        if camera is not None:
            query = query.where(streams.c.camera == camera)
        if kind is not None:
            query = query.where(streams.c.kind == kind.value)
        with self._read() as conn:
            return [q.key_from_row(r) for r in conn.execute(query)]

    def confirm(
        self, key: StreamKey, version: int, *, reason: str, author: str | None = None
    ) -> Event:
        """Confirm the active provisional ``version`` (a passing verify): a ``confirm`` event,
        the active pointer unchanged. Raises :class:`InvalidInput` when ``version`` is not the
        active version or not provisional."""
        self._need_reason(reason)
        with self._write() as conn:
            sid = q.stream_id(conn, key, lock=True)
            row = q.version_row(conn, sid, key, version)
            active = q.active_version(conn, sid, None)
            current = q.version_from_row(row, active, key)
            if active != version:
                raise InvalidInput(
                    f"{key} version {version} is not the active version ({_v(active)}): only "
                    "the active provisional version is confirmed"
                )
            if not is_provisional(current) or is_confirmed(q.event_rows(conn, sid, key), version):
                raise InvalidInput(f"{key} version {version} is not provisional")
            return self._append_confirm(conn, sid, key, version, author, reason)

    # ------------------------------------------------------------ internals

    def _default_author(self) -> str:
        return self._author or default_author()

    @staticmethod
    def _need_reason(reason: str) -> None:
        if not reason or not reason.strip():
            raise InvalidInput("a --reason is required: say why the active version changes")

    def _check_lineage(self, conn: Connection, artefact: Artefact) -> None:
        key = artefact.key
        lin = artefact.lineage
        for kind, number in (
            (ArtefactKind.INTRINSICS, lin.intrinsics_version),
            (ArtefactKind.HAND_EYE, lin.hand_eye_version),
            (ArtefactKind.HAND_EYE, lin.previous_hand_eye_version),
            (ArtefactKind.FIDUCIAL_REFERENCE, lin.fiducial_reference_version),
        ):
            if number is not None:
                other = StreamKey(kind=kind, camera=key.camera, lens=key.lens)
                q.version_row(conn, q.stream_id(conn, other), other, number)

    def _event_time(self, conn: Connection, sid: int) -> int:
        # Strictly after the stream's last event even if the wall clock stepped back (NTP).
        last = q.last_event_ns(conn, sid)
        now = self._clock()
        return now if last is None or now > last else last + 1

    def _version(
        self, conn: Connection, sid: int, key: StreamKey, number: int, active: int | None
    ) -> ArtefactVersion:
        return q.version_from_row(q.version_row(conn, sid, key, number), active, key)

    def _append_confirm(
        self,
        conn: Connection,
        sid: int,
        key: StreamKey,
        version: int,
        author: str | None,
        reason: str,
    ) -> Event:
        """The ``confirm`` event of the active provisional ``version`` (pointer unchanged)."""
        return self._append_event(
            conn,
            sid,
            key,
            Action.CONFIRM,
            version,
            version,
            version,
            forced=False,
            author=author,
            reason=reason,
            at=self._event_time(conn, sid),
        )

    def _append_event(
        self,
        conn: Connection,
        sid: int,
        key: StreamKey,
        action: Action,
        version: int,
        from_version: int | None,
        to_version: int | None,
        *,
        forced: bool,
        author: str | None,
        reason: str,
        at: int,
    ) -> Event:
        event = Event(
            key=key,
            action=action,
            version=version,
            from_version=from_version,
            to_version=to_version,
            forced=forced,
            author=author or self._default_author(),
            reason=reason,
            at_ns=at,
        )
        conn.execute(
            events.insert().values(stream_id=sid, **event.model_dump(mode="json", exclude={"key"}))
        )
        return event


def _v(number: int | None) -> str:
    return "none" if number is None else f"v{number}"
