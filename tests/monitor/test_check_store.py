"""The checks table on SQLite and the real PostgreSQL: insert, newest first, last success."""

from __future__ import annotations

from monitor.check.store import (
    CheckRecord,
    Trigger,
    insert_check,
    last_check,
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
