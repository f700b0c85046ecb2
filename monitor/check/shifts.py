"""Shift times: cron expressions read in an IANA time zone, safe across DST changes.

APScheduler's ``CronTrigger`` with a local time zone fires a 02:30 shift twice on the autumn
change and never on the spring one. :class:`ShiftTrigger` evaluates the cron on the local *wall
clock* instead and maps each wall time to one instant:

- a wall time that occurs twice (autumn) fires once, at its first occurrence;
- a wall time that does not exist (spring gap) fires at the first valid instant after the gap
  (02:30 on the spring-forward night in Europe/Berlin fires at 03:00 CEST);
- fire times are strictly increasing: a mapped instant not after the previous one is skipped
  (``*/30`` over a spring gap does not run 03:00 twice).

Times crossing the API are aware ``datetime``; the helpers below take and give int ns UTC.
"""

from __future__ import annotations

import itertools
import zoneinfo
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta, tzinfo

from apscheduler.triggers.base import BaseTrigger
from apscheduler.triggers.cron import CronTrigger

__all__ = ["ShiftTrigger", "fire_times", "last_fire_before", "longest_gap_s"]

_WEEK = timedelta(days=7)


def _wall(t: datetime, tz: tzinfo) -> datetime:
    """Local wall-clock time of ``t`` as a naive-value datetime tagged UTC (for the cron)."""
    return t.astimezone(tz).replace(tzinfo=UTC, fold=0)


def _exists(w: datetime, tz: tzinfo) -> bool:
    local = w.replace(tzinfo=tz, fold=0)
    return local.astimezone(UTC).astimezone(tz).replace(tzinfo=None) == w.replace(tzinfo=None)


def _instant(w: datetime, tz: tzinfo) -> datetime:
    """The instant of wall time ``w`` (first occurrence; after a gap, its end)."""
    if _exists(w, tz):
        return w.replace(tzinfo=tz, fold=0).astimezone(UTC)
    back = w
    for _ in range(24 * 60):  # walk back to the last wall minute before the gap
        back -= timedelta(minutes=1)
        if _exists(back, tz):
            return back.replace(tzinfo=tz, fold=0).astimezone(UTC) + timedelta(minutes=1)
    raise ValueError(f"no valid local time found before {w:%Y-%m-%d %H:%M} in {tz}")


class ShiftTrigger(BaseTrigger):  # type: ignore[misc]
    """A crontab expression on the wall clock of ``timezone`` (see the module docstring)."""

    def __init__(self, crontab: str, timezone: str) -> None:
        self.crontab = crontab
        self.tz = zoneinfo.ZoneInfo(timezone)
        self._cron = CronTrigger.from_crontab(crontab, timezone=UTC)

    def get_next_fire_time(
        self, previous_fire_time: datetime | None, now: datetime
    ) -> datetime | None:
        """The first shift instant after ``previous_fire_time`` (or at/after ``now``)."""
        if previous_fire_time is not None:
            floor = previous_fire_time
            w = _wall(previous_fire_time, self.tz)
            prev_w: datetime | None = w
        else:
            floor = now - timedelta(microseconds=1)
            w = _wall(now, self.tz) - timedelta(microseconds=1)
            prev_w = None
        for _ in range(10000):
            nxt = self._cron.get_next_fire_time(prev_w, w + timedelta(microseconds=1))
            if nxt is None:
                return None
            t = _instant(nxt, self.tz)
            if t > floor:
                return t
            w = prev_w = nxt
        return None

    def __str__(self) -> str:
        return f"shift[{self.crontab} {self.tz.key}]"


def _dt(t_ns: int) -> datetime:
    return datetime.fromtimestamp(t_ns // 1_000_000_000, UTC) + timedelta(
        microseconds=(t_ns % 1_000_000_000) // 1000
    )


def _ns(t: datetime) -> int:
    return int(t.timestamp()) * 1_000_000_000 + t.microsecond * 1000


def fire_times(triggers: Sequence[ShiftTrigger], start_ns: int, end_ns: int) -> list[int]:
    """Every shift instant in ``[start_ns, end_ns)`` of any trigger, sorted, ns UTC."""
    out: set[int] = set()
    start = _dt(start_ns)
    for trig in triggers:
        prev: datetime | None = None
        while True:
            t = trig.get_next_fire_time(prev, start)
            if t is None or _ns(t) >= end_ns:
                break
            out.add(_ns(t))
            prev = t
    return sorted(out)


def last_fire_before(triggers: Sequence[ShiftTrigger], now_ns: int) -> int | None:
    """The latest shift instant at or before ``now_ns`` within the past week, ns UTC."""
    week_ns = int(_WEEK.total_seconds()) * 1_000_000_000
    found = fire_times(triggers, now_ns - week_ns, now_ns + 1)
    return found[-1] if found else None


def longest_gap_s(triggers: Sequence[ShiftTrigger], now_ns: int) -> float | None:
    """Longest gap between consecutive shift instants over the next four weeks, seconds."""
    times = fire_times(triggers, now_ns, now_ns + 4 * int(_WEEK.total_seconds()) * 1_000_000_000)
    if len(times) < 2:
        return None
    return max(b - a for a, b in itertools.pairwise(times)) / 1e9
