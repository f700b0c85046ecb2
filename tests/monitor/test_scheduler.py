"""Catch-up at start-up from the checks table, with a controlled clock, on the virtual cell."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from monitor.check.checks import CheckRunner
from monitor.check.scheduler import MonitorScheduler
from monitor.check.store import Trigger, list_checks
from monitor.config import MonitorSettings, ShiftConfig
from tests.monitor.cellkit import Kit, make_kit
from tests.monitor.test_shifts import ns


@pytest.fixture
def kit(tmp_path: Path) -> Iterator[Kit]:
    k = make_kit(tmp_path, frames=6)
    yield k
    k.registry.close()


def scheduler(kit: Kit) -> MonitorScheduler:
    settings = MonitorSettings(
        timezone="Europe/Berlin",
        cameras=(kit.cfg,),
        shifts=(ShiftConfig(name="early", cron="0 6 * * *"),),
    )
    runner = CheckRunner(kit.cfg, kit.camera, kit.registry, kit.clock)
    return MonitorScheduler(settings, [runner], clock=kit.clock)


def test_missed_shift_runs_once_across_restarts(kit: Kit) -> None:
    kit.clock.t_ns = ns(2026, 12, 1, 7, 30)  # the 06:00 shift passed while the daemon was down
    assert scheduler(kit).catch_up() == 1
    rows = list_checks(kit.registry.engine, kit.cfg.serial)
    assert [(r.trigger, r.shift_ns) for r in rows] == [(Trigger.CATCH_UP, ns(2026, 12, 1, 6, 0))]
    kit.clock.advance(60)
    assert scheduler(kit).catch_up() == 0  # restarted again: the shift is covered
    kit.clock.t_ns = ns(2026, 12, 2, 5, 59)
    assert scheduler(kit).catch_up() == 0  # the next shift has not come yet
    kit.clock.t_ns = ns(2026, 12, 2, 6, 1)
    assert scheduler(kit).catch_up() == 1
    assert len(list_checks(kit.registry.engine, kit.cfg.serial)) == 2


def test_shift_job_stamps_its_shift(kit: Kit) -> None:
    kit.clock.t_ns = ns(2026, 12, 1, 6, 0) + 2_000_000_000  # the job runs 2 s late
    s = scheduler(kit)
    s.run_shift("early")
    (row,) = list_checks(kit.registry.engine, kit.cfg.serial)
    assert (row.trigger, row.shift_ns) == (Trigger.SCHEDULE, ns(2026, 12, 1, 6, 0))
    assert s.missed() == []


def test_a_crashing_check_does_not_stop_the_others(kit: Kit) -> None:
    s = scheduler(kit)

    class Boom(CheckRunner):
        def run(self, *a: object, **k: object) -> object:  # type: ignore[override]
            raise RuntimeError("bug")

    bad = Boom(kit.cfg, kit.camera, kit.registry, kit.clock)
    s.runners.insert(0, bad)
    kit.clock.t_ns = ns(2026, 12, 1, 7, 0)
    s.run_all(Trigger.SCHEDULE, None)
    assert len(list_checks(kit.registry.engine, kit.cfg.serial)) == 1
