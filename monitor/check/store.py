"""The one owner of the ``checks`` table (:mod:`registry.db.monitor_tables`): every read and write.

One row per fiducial check, any verdict, read back as its one row type :class:`CheckRecord`
(the daemon, the CLI and review alike). Times are int ns UTC; drifts metres and radians.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any

from sqlalchemy import Engine, func, select
from sqlalchemy.exc import SQLAlchemyError

from registry.core.drift import FailureReason, Verdict
from registry.db.engine import unavailable
from registry.db.monitor_tables import checks
from registry.errors import DatabaseUnavailable

__all__ = [
    "DB_ERRORS",
    "CheckRecord",
    "Trigger",
    "checks_between",
    "insert_check",
    "last_check",
    "last_check_before",
    "last_scheduled_ns",
    "last_success_ns",
    "list_checks",
]

DB_ERRORS: tuple[type[Exception], ...] = (SQLAlchemyError, DatabaseUnavailable)
"""What an unreachable or failing registry database raises (driver errors, or the registry's
one-line wrapper of them)."""

SUCCESS_VERDICTS = (Verdict.OK.value, Verdict.WARN.value, Verdict.ALARM.value)


class Trigger(StrEnum):
    """What started a check (the ``trigger`` column)."""

    SCHEDULE = "schedule"
    CATCH_UP = "catch-up"
    MANUAL = "manual"
    API = "api"


@dataclass(frozen=True)
class CheckRecord:
    """One stored check (the row of ``checks``; ``detail`` is the JSON column, parsed)."""

    camera: str
    lens: str
    trigger: Trigger
    started_ns: int
    finished_ns: int
    verdict: Verdict
    reason: FailureReason | None = None
    shift_ns: int | None = None
    translation_drift_m: float | None = None
    rotation_drift_rad: float | None = None
    noise_translation_m: float | None = None
    noise_rotation_rad: float | None = None
    frames_used: int = 0
    reprojection_rms_px: float | None = None
    intrinsics_version: int | None = None
    hand_eye_version: int | None = None
    reference_version: int | None = None
    detail: dict[str, Any] = field(default_factory=dict)
    id: int | None = None

    def to_json(self) -> dict[str, Any]:
        """Plain JSON form (enums as their values)."""
        d = asdict(self)
        d["trigger"] = self.trigger.value
        d["verdict"] = self.verdict.value
        d["reason"] = None if self.reason is None else self.reason.value
        return d


def insert_check(engine: Engine, record: CheckRecord) -> int:
    """Store ``record``; returns its row id."""
    values = record.to_json()
    values.pop("id")
    values["detail"] = json.dumps(record.detail, sort_keys=True, allow_nan=False)
    with engine.begin() as conn:
        result = conn.execute(checks.insert().values(**values))
        return int(result.inserted_primary_key[0])  # type: ignore[index]


def _record(row: Any) -> CheckRecord:
    m = dict(row._mapping)
    m["trigger"] = Trigger(m["trigger"])
    m["verdict"] = Verdict(m["verdict"])
    m["reason"] = None if m["reason"] is None else FailureReason(m["reason"])
    m["detail"] = json.loads(m["detail"] or "{}")
    return CheckRecord(**m)


def list_checks(engine: Engine, camera: str, limit: int = 100) -> list[CheckRecord]:
    """The latest ``limit`` checks of ``camera``, newest first."""
    query = (
        select(checks)
        .where(checks.c.camera == camera)
        .order_by(checks.c.finished_ns.desc(), checks.c.id.desc())
        .limit(limit)
    )
    with engine.connect() as conn:
        return [_record(r) for r in conn.execute(query)]


def last_check(engine: Engine, camera: str) -> CheckRecord | None:
    """The most recent check of ``camera``."""
    found = list_checks(engine, camera, 1)
    return found[0] if found else None


def last_success_ns(engine: Engine, camera: str) -> int | None:
    """Finish time of the last check of ``camera`` that measured the fiducial."""
    query = select(func.max(checks.c.finished_ns)).where(
        checks.c.camera == camera, checks.c.verdict.in_(SUCCESS_VERDICTS)
    )
    with engine.connect() as conn:
        value = conn.execute(query).scalar()
    return None if value is None else int(value)


def last_scheduled_ns(engine: Engine, camera: str) -> int | None:
    """The latest shift (``shift_ns``) a check of ``camera`` ran for, scheduled or caught up."""
    query = select(func.max(checks.c.shift_ns)).where(checks.c.camera == camera)
    with engine.connect() as conn:
        value = conn.execute(query).scalar()
    return None if value is None else int(value)


def last_check_before(engine: Engine, camera: str, t_ns: int) -> CheckRecord | None:
    """The last check of ``camera`` finished at or before ``t_ns`` (ns UTC), or ``None``.

    An unreachable database raises :class:`~registry.errors.DatabaseUnavailable`."""
    query = (
        select(checks)
        .where(checks.c.camera == camera, checks.c.finished_ns <= t_ns)
        .order_by(checks.c.finished_ns.desc())
        .limit(1)
    )
    with unavailable(engine), engine.connect() as conn:
        row = conn.execute(query).first()
    return None if row is None else _record(row)


def checks_between(
    engine: Engine, since_ns: int | None, until_ns: int | None, camera: str | None
) -> list[CheckRecord]:
    """Checks finished in ``[since_ns, until_ns)`` (ns UTC; ``None``: unbounded), of ``camera``
    or of every camera, oldest first. An unreachable database raises
    :class:`~registry.errors.DatabaseUnavailable`."""
    query = select(checks).order_by(checks.c.finished_ns)
    if since_ns is not None:
        query = query.where(checks.c.finished_ns >= since_ns)
    if until_ns is not None:
        query = query.where(checks.c.finished_ns < until_ns)
    if camera is not None:
        query = query.where(checks.c.camera == camera)
    with unavailable(engine), engine.connect() as conn:
        return [_record(r) for r in conn.execute(query)]
