"""Fault: values the pick index cannot hold, on SQLite and PostgreSQL. An inlier count past int32,
a time past int64, a NUL or newline in a pick id, and a row the database itself refuses: each
costs its own row only, is counted (``calwatch_pick_index_errors_total``) and logged, the index
thread survives and closes at once, and ``review reindex`` skips and names the row."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from prometheus_client import CollectorRegistry
from sqlalchemy import select, text

from monitor.picklog import PickLogger
from monitor.picklog.index import PickIndex
from monitor.picklog.pick_rows import PickIndexEntry
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks
from tests.cli.helpers import calwatch
from tests.monitor.picklog import synth

T0 = synth.T0_NS


def entry(i: int, tmp: Path, **over: Any) -> PickIndexEntry:
    base: dict[str, Any] = {
        "pick_id": f"ix-{i:03d}",
        "camera": "cam0",
        "time_ns": T0 + i,
        "outcome": "success",
        "inliers": 4,
        "file": tmp / "picks-x.mcap",
        "sequence": i + 1,
        "reprojection_rms_px": 0.2,
    }
    base.update(over)
    return PickIndexEntry(**base)


def indexed(url: str) -> list[str]:
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            return sorted(conn.execute(select(picks.c.pick_id)).scalars())
    finally:
        engine.dispose()


BAD = {
    "inliers 2^31": {"inliers": 2**31},
    "inliers 2^63": {"inliers": 2**63},
    "time 2^63": {"time_ns": 2**63},
    "NUL in id": {"pick_id": "ix-\x00-nul"},
    "newline in id": {"pick_id": "ix-\n-nl"},
}


@pytest.mark.parametrize("bad", list(BAD), ids=list(BAD))
def test_one_bad_row_costs_no_other_row(migrated_url: str, tmp_path: Path, bad: str) -> None:
    """Fault: one entry with a value out of the index's range in a batch of 20. Holds: the 19
    others are indexed, the bad one is counted as ``invalid_row``; the thread indexes later
    entries and closes in well under a second."""
    reg = CollectorRegistry()
    index = PickIndex(migrated_url, registry=reg, flush_interval_s=0.05)
    try:
        for i in range(20):
            index(entry(i, tmp_path, **(BAD[bad] if i == 7 else {})))
        assert index.flush(10)
        index(entry(50, tmp_path))
        assert index.flush(10)
    finally:
        t = time.perf_counter()
        index.close()
        assert time.perf_counter() - t < 1.0
    expected = sorted(f"ix-{i:03d}" for i in [*range(20), 50] if i != 7)
    assert indexed(migrated_url) == expected
    assert reg.get_sample_value("calwatch_pick_index_errors_total", {"reason": "invalid_row"}) == 1
    assert reg.get_sample_value("calwatch_pick_index_rows_total") == 20


def test_a_row_the_database_refuses_is_retried_alone(migrated_url: str, tmp_path: Path) -> None:
    """Fault: the database refuses one row of a batch for a reason no check foresaw (here a
    trigger on PostgreSQL). Holds: the batch is retried row by row; 19 of 20 rows are indexed,
    the refused one is counted as ``db_error``."""
    if not migrated_url.startswith("postgresql"):
        pytest.skip("SQLite reports a trigger's RAISE as a constraint error (the duplicate path)")
    engine = make_engine(migrated_url)
    with engine.begin() as conn:
        conn.execute(
            text(
                "CREATE FUNCTION refuse_poison() RETURNS trigger AS $$ BEGIN "
                "IF NEW.pick_id = 'ix-007' THEN RAISE EXCEPTION 'poison row'; END IF; "
                "RETURN NEW; END $$ LANGUAGE plpgsql"
            )
        )
        conn.execute(
            text(
                "CREATE TRIGGER refuse_poison BEFORE INSERT ON picks "
                "FOR EACH ROW EXECUTE FUNCTION refuse_poison()"
            )
        )
    engine.dispose()
    reg = CollectorRegistry()
    with PickIndex(migrated_url, registry=reg, flush_interval_s=0.05) as index:
        for i in range(20):
            index(entry(i, tmp_path))
        assert index.flush(10)
    assert indexed(migrated_url) == sorted(f"ix-{i:03d}" for i in range(20) if i != 7)
    assert reg.get_sample_value("calwatch_pick_index_errors_total", {"reason": "db_error"}) == 1


def test_reindex_skips_and_names_a_bad_row_of_an_old_file(
    migrated_url: str, tmp_path: Path
) -> None:
    """Fault: a file written before the boundary checks existed holds picks with inliers 2^31,
    time 2^63 and a NUL in the pick id. Holds: ``review reindex`` exits 0, indexes the 5 good
    picks and lists each bad one by file and pick id with what is wrong."""
    rng = np.random.default_rng(6)
    d = tmp_path / "picks"
    with PickLogger(
        d, [synth.calibration()], registry=CollectorRegistry(), max_clock_ahead_s=1e12
    ) as lg:
        for i in range(8):
            p = synth.pick(i, rng, with_frame=False)
            # what an old calwatch let through (the Pick's checks are bypassed on purpose)
            if i == 2:
                object.__setattr__(p, "inliers", 2**31)
            if i == 4:
                object.__setattr__(p, "time_ns", 2**63)
            if i == 6:
                object.__setattr__(p, "pick_id", "p\x00nul")
            lg.log(p)
    r = calwatch("--db", migrated_url, "review", "reindex", str(d), "--json")
    assert r.code == 0, r.err
    report = json.loads(r.out)
    assert report["inserted"] == 5, report
    problems = report["problems"]
    assert len(problems) == 3, problems
    assert "'p000002'" in problems[0] and "inliers 2147483648 is out of range" in problems[0]
    assert "'p000004'" in problems[1] and "time_ns 9223372036854775808" in problems[1]
    assert "'p\\x00nul'" in problems[2] and "control character" in problems[2]
    assert indexed(migrated_url) == [f"p{i:06d}" for i in (0, 1, 3, 5, 7)]
