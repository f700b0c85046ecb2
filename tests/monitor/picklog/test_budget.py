"""The size budget: derived from the file system (fraction, free-space floor), exported as gauges,
a start-up warning when it cannot hold the retention age; and the index follows the files that
retention deletes (rows marked, not lost), as `review reindex` does for files gone otherwise."""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from prometheus_client import CollectorRegistry
from sqlalchemy import select

from monitor.picklog import FileRemoval, PickLogger, Retention, Rotation
from monitor.picklog.index import PickIndex
from monitor.picklog.reindex import reindex
from monitor.picklog.retention import retention_pass
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks
from tests.monitor.picklog import synth

GB = 10**9
DAY_NS = 86_400 * 10**9


@dataclass(frozen=True)
class Usage:
    total: int
    free: int


def make(d: Path, name: str, size: int, mtime_ns: int) -> Path:
    p = d / name
    p.write_bytes(b"x" * size)
    os.utime(p, ns=(mtime_ns, mtime_ns))
    return p


def test_budget_is_the_smallest_of_cap_fraction_and_free_space_floor() -> None:
    r = Retention(max_total_bytes=None, disk_fraction=0.8, min_free_bytes=10 * GB)
    assert r.budget_bytes(0, Usage(1000 * GB, 1000 * GB)) == 800 * GB
    # the disk filled by others: keep 10 GB free, whatever the fraction says
    assert r.budget_bytes(300 * GB, Usage(1000 * GB, 5 * GB)) == 295 * GB
    capped = Retention(max_total_bytes=50 * GB, disk_fraction=None, min_free_bytes=10 * GB)
    assert capped.budget_bytes(0, Usage(1000 * GB, 900 * GB)) == 50 * GB
    assert Retention(max_total_bytes=None).budget_bytes(0, Usage(1, 1)) is None


def test_free_space_floor_deletes_the_oldest_files(tmp_path: Path) -> None:
    now = 10 * DAY_NS
    a = make(tmp_path, "a.mcap", 300, now - 3 * DAY_NS)
    make(tmp_path, "b.mcap", 300, now - 2 * DAY_NS)
    make(tmp_path, "c.mcap.active", 100, now)
    policy = Retention(max_age_s=None, min_free_bytes=1000)
    done = retention_pass(tmp_path, policy, now, lambda _: Usage(10_000, 800))
    assert done.deleted == [a]  # 800 free + 300 freed >= 1000
    assert (done.budget_bytes, done.used_bytes, done.finished_bytes) == (400, 400, 300)
    assert done.rate_bytes_per_s == pytest.approx(400 / (3 * 86_400))


def test_start_up_exports_the_budget_and_warns_when_it_cannot_hold_the_age(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    now = time.time_ns()
    for i in range(4):  # finished 4, 3, 2, 1 days ago: 3 MB written in 4 days
        make(tmp_path, f"picks-{i}.mcap", 1_000_000, now - (4 - i) * DAY_NS)
    reg = CollectorRegistry()
    policy = Retention(max_age_s=90 * 86_400, disk_fraction=0.5, min_free_bytes=0)
    with caplog.at_level(logging.WARNING):
        lg = PickLogger(
            tmp_path,
            [synth.calibration()],
            registry=reg,
            retention=policy,
            disk_usage=lambda _: Usage(20_000_000, 19_000_000),
        )
        lg.close()
    assert reg.get_sample_value("calwatch_pick_log_budget_bytes") == 10_000_000
    assert reg.get_sample_value("calwatch_pick_log_used_bytes") == 4_000_000
    horizon = reg.get_sample_value("calwatch_pick_log_budget_horizon_seconds")
    assert horizon == pytest.approx(10 / 0.75 * 86_400, rel=0.01)  # 10 MB at 0.75 MB/day
    assert reg.get_sample_value("calwatch_pick_log_budget_short") == 1
    (warning,) = [r for r in caplog.records if "size budget" in r.getMessage()]
    assert "holds 13.3 days" in warning.getMessage() and "90.0 days" in warning.getMessage()
    # a budget that holds the age: no warning, not short
    caplog.clear()
    reg2 = CollectorRegistry()
    with caplog.at_level(logging.WARNING):
        PickLogger(
            tmp_path,
            [synth.calibration()],
            registry=reg2,
            retention=Retention(max_age_s=5 * 86_400, disk_fraction=0.5),
            disk_usage=lambda _: Usage(20_000_000, 19_000_000),
        ).close()
    assert reg2.get_sample_value("calwatch_pick_log_budget_short") == 0
    assert not [r for r in caplog.records if "size budget" in r.getMessage()]


def _marks(url: str) -> dict[str, tuple[str | None, int | None]]:
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            rows = conn.execute(
                select(picks.c.pick_id, picks.c.file_removed_by, picks.c.file_removed_ns)
            ).all()
    finally:
        engine.dispose()
    return {r.pick_id: (r.file_removed_by, r.file_removed_ns) for r in rows}


def test_retention_marks_the_index_rows_of_deleted_files(migrated_url: str, tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    clock_ns = [synth.T0_NS]
    with PickIndex(migrated_url, registry=CollectorRegistry()) as index:
        with PickLogger(
            tmp_path,
            [synth.calibration()],
            registry=CollectorRegistry(),
            rotation=Rotation(max_bytes=1),  # one pick per file
            retention=Retention(max_age_s=None, max_total_bytes=1),  # keep only the newest
            clock=lambda: clock_ns[0],
            index_sink=index,
            removal_sink=index.files_removed,
            max_frame_wait_s=None,
        ) as lg:
            for i in range(4):
                clock_ns[0] += 10**9
                lg.log(synth.pick(i, rng, with_frame=False))
                deadline = time.monotonic() + 5
                while lg.queue_depth and time.monotonic() < deadline:
                    time.sleep(0.01)
        assert index.flush()
    marks = _marks(migrated_url)
    assert len(marks) == 4  # every row is kept
    removed = sorted(p for p, (by, _) in marks.items() if by == FileRemoval.RETENTION)
    assert removed == ["p000000", "p000001", "p000002"]
    assert all(ns is not None and ns > synth.T0_NS for p, (_, ns) in marks.items() if p in removed)
    assert marks["p000003"] == (None, None)
    (left,) = tmp_path.glob("*.mcap")
    # reindex: a file deleted by hand is marked missing; a restored one is unmarked
    moved = left.rename(tmp_path / "elsewhere.bak")
    engine = make_engine(migrated_url)
    try:
        report = reindex(engine, tmp_path, now_ns=synth.T0_NS + DAY_NS)
        assert report.marked_missing == 1
        assert _marks(migrated_url)["p000003"] == ("missing", synth.T0_NS + DAY_NS)
        moved.rename(left)
        report = reindex(engine, tmp_path)
    finally:
        engine.dispose()
    assert (report.unmarked, report.marked_missing) == (1, 0)
    assert _marks(migrated_url)["p000003"] == (None, None)
    assert _marks(migrated_url)["p000000"][0] == "retention"  # gone still: marked still
