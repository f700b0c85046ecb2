"""The pick index: a real PickLogger feeding PickIndex on SQLite and PostgreSQL; duplicates and
database failures are counted and never lose the pick from its file; reindex rebuilds it."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from prometheus_client import CollectorRegistry
from sqlalchemy import func, select

from monitor.picklog import PickLogger, read_picks
from monitor.picklog.index import PickIndex
from monitor.picklog.pick_rows import PickIndexEntry
from monitor.picklog.reindex import reindex
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks
from tests.monitor.picklog import synth

# A port nothing listens on: connection refused at once.
DEAD_PG = "postgresql+psycopg://postgres@127.0.0.1:9/test?connect_timeout=2"


def _log(
    directory: Path,
    sink: PickIndex | None,
    ids: list[int],
    rng_seed: int = 3,
    recent_ids: int = 65536,
) -> None:
    rng = np.random.default_rng(rng_seed)
    with PickLogger(
        directory,
        [synth.calibration()],
        registry=CollectorRegistry(),
        max_frame_wait_s=None,
        max_queued_frames=64,
        index_sink=sink,
        recent_ids=recent_ids,
    ) as lg:
        for i in ids:
            lg.log(synth.pick(i, rng, with_frame=i % 3 == 0))


def _rows(url: str) -> list[tuple[str, str, int, str, int, float | None, str, int]]:
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            return [
                tuple(r)  # type: ignore[misc]
                for r in conn.execute(
                    select(
                        picks.c.pick_id,
                        picks.c.camera,
                        picks.c.time_ns,
                        picks.c.outcome,
                        picks.c.inliers,
                        picks.c.reprojection_rms_px,
                        picks.c.file,
                        picks.c.sequence,
                    ).order_by(picks.c.time_ns)
                )
            ]
    finally:
        engine.dispose()


def _value(reg: CollectorRegistry, name: str, **labels: str) -> float:
    v = reg.get_sample_value(name, labels)
    return 0.0 if v is None else v


def test_sink_indexes_every_written_pick(migrated_url: str, tmp_path: Path) -> None:
    reg = CollectorRegistry()
    with PickIndex(migrated_url, registry=reg, batch_size=7) as sink:
        _log(tmp_path, sink, list(range(25)))
    rows = _rows(migrated_url)
    stored = [p for f in sorted(tmp_path.glob("*.mcap")) for p in read_picks(f)]
    assert len(rows) == len(stored) == 25
    for row, s in zip(rows, stored, strict=True):
        r = s.record
        assert row == (
            r.pick_id,
            r.camera_serial,
            r.time_ns,
            r.outcome.value,
            r.inliers,
            pytest.approx(0.3),
            str(s.path.absolute()),
            s.sequence,
        )
    assert _value(reg, "calwatch_pick_index_rows_total") == 25
    assert _value(reg, "calwatch_pick_index_pending") == 0


def test_duplicate_pick_id_counted_and_kept_in_file(
    migrated_url: str, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    reg = CollectorRegistry()
    # The logger refuses a pick id among its recent ones (test_logger); one it has forgotten
    # (recent_ids=1 here; a daemon restart in the field) reaches the file, and the index keeps
    # the first row and counts the second.
    with PickIndex(migrated_url, registry=reg) as sink:
        _log(tmp_path, sink, [0, 1, 2, 1, 3], recent_ids=1)  # p000001 twice
    assert [r[0] for r in _rows(migrated_url)] == ["p000000", "p000001", "p000002", "p000003"]
    assert _value(reg, "calwatch_pick_index_errors_total", reason="duplicate") == 1
    assert _value(reg, "calwatch_pick_index_rows_total") == 4
    ids = [p.record.pick_id for f in tmp_path.glob("*.mcap") for p in read_picks(f)]
    assert ids.count("p000001") == 2  # both are in the file
    assert "duplicate pick id 'p000001' for camera 'cam0'" in caplog.text


def test_unmigrated_database_is_a_counted_error_not_a_lost_pick(
    db_url: str, tmp_path: Path
) -> None:
    reg = CollectorRegistry()
    with PickIndex(db_url, registry=reg) as sink:  # no picks table: every insert fails
        _log(tmp_path, sink, list(range(5)))
    assert _value(reg, "calwatch_pick_index_errors_total", reason="db_error") == 5
    assert len([p for f in tmp_path.glob("*.mcap") for p in read_picks(f)]) == 5
    # the index is rebuilt from the files once the database is there
    from registry.db import migrate

    engine = make_engine(db_url)
    try:
        migrate.upgrade(engine)
        report = reindex(engine, tmp_path)
    finally:
        engine.dispose()
    assert (report.files, report.picks, report.inserted) == (1, 5, 5)


def test_unreachable_database_never_blocks_log_and_is_retried(tmp_path: Path) -> None:
    reg = CollectorRegistry()
    sink = PickIndex(DEAD_PG, registry=reg, retry_interval_s=0.05, close_timeout_s=0.5)
    entry = PickIndexEntry("x", "cam0", synth.T0_NS, "success", 4, tmp_path / "a.mcap", 1)
    t = time.perf_counter()
    for _ in range(1000):
        sink(entry)
    assert time.perf_counter() - t < 0.5  # a deque append each, no I/O
    deadline = time.monotonic() + 10
    while _value(reg, "calwatch_pick_index_errors_total", reason="db_unavailable") < 2:
        assert time.monotonic() < deadline, "no retry counted"
        time.sleep(0.05)
    t = time.perf_counter()
    sink.close()  # bounded by close_timeout_s, entries still pending
    assert time.perf_counter() - t < 5
    assert _value(reg, "calwatch_pick_index_pending") == 1000
    assert not any(th.name == "pick-index" and th.is_alive() for th in threading.enumerate())


def test_overflow_is_counted(tmp_path: Path) -> None:
    reg = CollectorRegistry()
    sink = PickIndex(DEAD_PG, registry=reg, max_pending=10, retry_interval_s=5, close_timeout_s=0)
    entry = PickIndexEntry("x", "cam0", synth.T0_NS, "success", 4, tmp_path / "a.mcap", 1)
    for _ in range(15):
        sink(entry)
    sink.close()
    assert _value(reg, "calwatch_pick_index_errors_total", reason="overflow") >= 5


def test_reindex_idempotent_active_torn_and_corrupt_files(
    migrated_url: str, tmp_path: Path
) -> None:
    _log(tmp_path, None, list(range(6)))
    (done,) = tmp_path.glob("*.mcap")
    # an unfinished file (a crash before rotation): the same picks under other ids, torn tail
    data = done.read_bytes()
    active = tmp_path / "picks-zz.mcap.active"
    active.write_bytes(data.replace(b"p00000", b"q00000")[: len(data) // 2])
    torn_kept = len(list(read_picks(active)))  # the stream reader's count of complete picks
    assert 0 < torn_kept < 6
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 50)
    engine = make_engine(migrated_url)
    try:
        report = reindex(engine, tmp_path)
        assert report.files == 2 and len(report.problems) == 1 and "junk.mcap" in report.problems[0]
        assert report.inserted == report.picks == 6 + torn_kept
        again = reindex(engine, tmp_path)
        assert (again.inserted, again.already, again.duplicates) == (0, 6 + torn_kept, [])
        with engine.connect() as conn:
            n = conn.execute(select(func.count()).select_from(picks)).scalar_one()
            files = {r[0] for r in conn.execute(select(picks.c.file).distinct())}
        assert n == 6 + torn_kept
        assert files == {str(done.absolute()), str((tmp_path / "picks-zz.mcap").absolute())}
        # the same pick id for the same camera in another file is a duplicate, not indexed
        copy = tmp_path / "picks-zzz.mcap"
        copy.write_bytes(data)
        dup = reindex(engine, tmp_path)
        assert dup.inserted == 0 and len(dup.duplicates) == 6
        assert "duplicate pick id 'p000000' for camera 'cam0'" in dup.duplicates[0]
    finally:
        engine.dispose()
