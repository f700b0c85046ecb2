"""The checks table on SQLite and the real PostgreSQL: insert, newest first, last success, the
last check before a time and the checks of a window (what review reads)."""

from __future__ import annotations

from dataclasses import replace

from monitor.check.store import (
    CheckRecord,
    Trigger,
    checks_between,
    insert_check,
    last_check,
    last_check_before,
    last_scheduled_ns,
    last_success_ns,
    list_checks,
)
from registry.core.drift import FailureReason, Verdict
from registry.db.engine import make_engine
from tests.registry.dbs import db_url, migrated_url  # noqa: F401


def rec(t: int, verdict: Verdict, **kw: object) -> CheckRecord:
    return CheckRecord(
        camera="CAM1",
        lens="L",
        trigger=Trigger.SCHEDULE,
        started_ns=t - 10,
        finished_ns=t,
        verdict=verdict,
        detail={"message": "x", "T": [1.5, None]},
        **kw,  # type: ignore[arg-type]
    )


def test_round_trip_and_queries(migrated_url: str) -> None:  # noqa: F811
    engine = make_engine(migrated_url)
    try:
        assert last_check(engine, "CAM1") is None and last_success_ns(engine, "CAM1") is None
        t0 = 1_800_000_000_000_000_000
        ok = rec(t0, Verdict.OK, shift_ns=t0 - 100, translation_drift_m=1e-4, frames_used=5)
        insert_check(engine, ok)
        bad = rec(
            t0 + 50, Verdict.FAILED, reason=FailureReason.CAMERA_UNAVAILABLE, shift_ns=t0 + 40
        )
        row_id = insert_check(engine, bad)
        rows = list_checks(engine, "CAM1")
        assert [r.verdict for r in rows] == [Verdict.FAILED, Verdict.OK]
        assert rows[0].id == row_id and rows[0].reason is FailureReason.CAMERA_UNAVAILABLE
        assert rows[1].detail == {"message": "x", "T": [1.5, None]}
        assert rows[1].translation_drift_m == 1e-4 and rows[1].frames_used == 5
        assert last_success_ns(engine, "CAM1") == t0  # the failed check does not count
        assert last_scheduled_ns(engine, "CAM1") == t0 + 40
        assert list_checks(engine, "OTHER") == []
    finally:
        engine.dispose()


def test_last_check_before_and_the_half_open_window(migrated_url: str) -> None:  # noqa: F811
    engine = make_engine(migrated_url)
    try:
        t0 = 1_800_000_000_000_000_000
        for k, verdict in enumerate([Verdict.OK, Verdict.ALARM, Verdict.WARN]):
            insert_check(engine, rec(t0 + 100 * k, verdict))
        insert_check(engine, replace(rec(t0 + 50, Verdict.OK), camera="CAM2"))
        assert last_check_before(engine, "CAM1", t0 - 1) is None
        at = last_check_before(engine, "CAM1", t0 + 100)  # at or before: the one at t0 + 100
        assert at is not None and at.verdict is Verdict.ALARM and at.finished_ns == t0 + 100
        assert at.detail == {"message": "x", "T": [1.5, None]}
        window = checks_between(engine, t0, t0 + 200, "CAM1")  # [since, until): t0 + 200 out
        assert [r.finished_ns for r in window] == [t0, t0 + 100]
        everyone = checks_between(engine, None, None, None)
        assert [(r.camera, r.finished_ns) for r in everyone] == [
            ("CAM1", t0),
            ("CAM2", t0 + 50),
            ("CAM1", t0 + 100),
            ("CAM1", t0 + 200),
        ]
    finally:
        engine.dispose()
