"""The database goes away while the daemon runs: checks go on with the calibration last loaded,
the fault shows in /healthz and a metric, and both recover when it is back."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from prometheus_client import CollectorRegistry

from monitor.check.checks import CheckRunner
from monitor.check.metrics import MonitorMetrics
from monitor.check.scheduler import MonitorScheduler
from monitor.check.store import Trigger, list_checks
from monitor.config import MonitorSettings
from monitor.daemon.state import DaemonState
from registry.core.drift import Verdict
from tests.monitor.cellkit import Kit, make_kit


@pytest.fixture
def kit(tmp_path: Path) -> Iterator[Kit]:
    k = make_kit(tmp_path, frames=6)
    yield k
    k.registry.close()


def test_checks_continue_on_the_cached_calibration(kit: Kit, tmp_path: Path) -> None:
    reg = CollectorRegistry()
    metrics = MonitorMetrics(reg, version="t", opencv="5", python="3")
    runner = CheckRunner(kit.cfg, kit.camera, kit.registry, kit.clock, metrics)
    sched = MonitorScheduler(MonitorSettings(cameras=(kit.cfg,)), [runner], clock=kit.clock)
    state = DaemonState(kit.registry, [runner], sched, metrics, reg, None, 1024, "t", kit.clock)
    state.refresh_calibrations()
    assert runner.snapshot is not None and runner.snapshot.reference_version == 1

    db = tmp_path / "calwatch.db"
    aside = tmp_path / "aside.db"
    kit.registry.engine.dispose()
    db.rename(aside)
    db.mkdir()  # the path now cannot be opened as a database: unreachable
    try:
        res = runner.run(Trigger.SCHEDULE)
        assert res.record.verdict is Verdict.OK, res.outcome.detail  # measured, cached set
        assert res.record.id is None and res.record.reference_version == 1
        assert runner.db_fault is not None and "unreachable" in runner.db_fault
        health = state.health()
        assert health["status"] == "degraded" and not health["database"]["ok"]
        assert reg.get_sample_value("calwatch_registry_database_up") == 0.0
        assert state.active_calibrations()["source"] == "cache"
        assert (
            reg.get_sample_value(
                "calwatch_check_verdict", {"camera": kit.cfg.serial, "verdict": "ok"}
            )
            == 1.0
        )
    finally:
        db.rmdir()
        aside.rename(db)
        kit.registry.engine.dispose()
    assert runner.run(Trigger.SCHEDULE).record.id is not None
    assert state.probe_db()
    assert reg.get_sample_value("calwatch_registry_database_up") == 1.0
    assert len(list_checks(kit.registry.engine, kit.cfg.serial)) == 1
