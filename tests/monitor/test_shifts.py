"""Shift times across both DST changes with a controlled clock (fire times computed, no sleep)."""

from __future__ import annotations

from datetime import UTC, datetime
from zoneinfo import ZoneInfo

import pytest
from apscheduler.triggers.cron import CronTrigger

from monitor.check.shifts import ShiftTrigger, fire_times, last_fire_before, longest_gap_s

BERLIN = ZoneInfo("Europe/Berlin")


def ns(*a: int, tz: ZoneInfo = BERLIN) -> int:
    return int(datetime(*a, tzinfo=tz).timestamp()) * 1_000_000_000


def local(times: list[int]) -> list[str]:
    return [datetime.fromtimestamp(t / 1e9, BERLIN).isoformat() for t in times]


def test_stock_cron_trigger_doubles_the_autumn_shift() -> None:
    """The pitfall this module exists for (pins APScheduler's behaviour)."""
    c = CronTrigger.from_crontab("30 2 * * *", timezone=BERLIN)
    first = c.get_next_fire_time(None, datetime(2026, 10, 25, 0, 0, tzinfo=BERLIN))
    second = c.get_next_fire_time(first, first)
    assert first is not None and second is not None
    assert first.date() == second.date()  # the same night, twice, an hour apart
    assert second.timestamp() - first.timestamp() == 3600
    assert first.strftime("%H:%M") == second.strftime("%H:%M") == "02:30"


def test_autumn_repeated_hour_runs_once() -> None:
    t = ShiftTrigger("30 2 * * *", "Europe/Berlin")
    got = local(fire_times([t], ns(2026, 10, 24, 0, 0), ns(2026, 10, 27, 0, 0)))
    assert got == [
        "2026-10-24T02:30:00+02:00",
        "2026-10-25T02:30:00+02:00",  # the first 02:30; the second (CET) does not run
        "2026-10-26T02:30:00+01:00",
    ]


def test_spring_missing_hour_runs_at_the_next_valid_instant() -> None:
    t = ShiftTrigger("30 2 * * *", "Europe/Berlin")
    got = local(fire_times([t], ns(2026, 3, 28, 0, 0), ns(2026, 3, 31, 0, 0)))
    assert got == [
        "2026-03-28T02:30:00+01:00",
        "2026-03-29T03:00:00+02:00",  # 02:30 does not exist: at the end of the gap
        "2026-03-30T02:30:00+02:00",
    ]


def test_half_hourly_over_the_gap_has_no_duplicate() -> None:
    t = ShiftTrigger("*/30 * * * *", "Europe/Berlin")
    got = fire_times([t], ns(2026, 3, 29, 1, 0), ns(2026, 3, 29, 4, 1))
    assert local(got) == [
        "2026-03-29T01:00:00+01:00",
        "2026-03-29T01:30:00+01:00",
        "2026-03-29T03:00:00+02:00",
        "2026-03-29T03:30:00+02:00",
        "2026-03-29T04:00:00+02:00",
    ]
    assert len(set(got)) == len(got)


@pytest.mark.parametrize("day", [(2026, 3, 29), (2026, 10, 25)])
def test_three_shifts_keep_their_local_hours_across_dst(day: tuple[int, int, int]) -> None:
    t = ShiftTrigger("0 6,14,22 * * *", "Europe/Berlin")
    got = local(fire_times([t], ns(*day, 0, 0), ns(*day, 23, 59)))
    assert [g[11:16] for g in got] == ["06:00", "14:00", "22:00"]


def test_last_fire_and_gap() -> None:
    t = ShiftTrigger("0 6,14,22 * * *", "Europe/Berlin")
    assert last_fire_before([t], ns(2026, 6, 1, 13, 59)) == ns(2026, 6, 1, 6, 0)
    assert last_fire_before([t], ns(2026, 6, 1, 14, 0)) == ns(2026, 6, 1, 14, 0)
    assert longest_gap_s([t], ns(2026, 6, 1, 0, 0)) == 8 * 3600
    weekday = ShiftTrigger("0 6 * * mon-fri", "UTC")
    assert longest_gap_s([weekday], ns(2026, 6, 1, 0, 0, tz=ZoneInfo("UTC"))) == 3 * 86400
    assert datetime.fromtimestamp(0, UTC).year == 1970
