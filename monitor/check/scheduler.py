"""The shift scheduler: APScheduler 3.x, jobs in memory, catch-up of a missed shift at start-up.

Jobs are never persisted (a persistent store with fixed ids loses the catch-up, PITFALLS); the
``checks`` table is the memory instead: at start-up, a camera whose last check finished before
the last scheduled shift gets one ``catch-up`` check for that shift. Each shift job runs every
camera's check with ``coalesce`` (a backlog runs once), ``max_instances=1`` and a generous
``misfire_grace_time``; the check runner never raises, and anything unexpected is logged with
its traceback and the scheduler keeps going.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime

from apscheduler.schedulers.background import BackgroundScheduler
from apscheduler.triggers.interval import IntervalTrigger

from monitor.check.checks import CheckRunner
from monitor.check.shifts import ShiftTrigger, last_fire_before
from monitor.check.store import DB_ERRORS, Trigger, last_check
from monitor.config import MonitorSettings

__all__ = ["MonitorScheduler"]

log = logging.getLogger(__name__)


class MonitorScheduler:
    """Shift checks of ``runners`` per ``settings``; ``check_every_s`` replaces the shifts with
    a fixed interval (accelerated demo). ``clock``: int ns UTC."""

    def __init__(
        self,
        settings: MonitorSettings,
        runners: Sequence[CheckRunner],
        *,
        check_every_s: float | None = None,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self.settings = settings
        self.runners = list(runners)
        self.check_every_s = check_every_s
        self.clock = clock
        tz = settings.timezone or "UTC"
        self.triggers = {s.name: ShiftTrigger(s.cron, tz) for s in settings.shifts}
        self._sched = BackgroundScheduler(
            timezone=UTC,
            job_defaults={
                "coalesce": True,
                "max_instances": 1,
                "misfire_grace_time": settings.misfire_grace_s,
            },
        )

    @property
    def running(self) -> bool:
        return bool(self._sched.running)

    def start(self) -> None:
        """Add the jobs (in memory) and start the background thread; then queue catch-up."""
        if self.check_every_s is not None:
            self._sched.add_job(
                self.run_all,
                IntervalTrigger(seconds=self.check_every_s, timezone=UTC),
                args=[Trigger.SCHEDULE, None],
                id="accelerated",
                name=f"every {self.check_every_s} s",
            )
        else:
            for name, trig in self.triggers.items():
                self._sched.add_job(self.run_shift, trig, args=[name], id=f"shift:{name}")
        self._sched.add_job(self.catch_up, id="catch-up", name="catch-up at start-up")
        self._sched.start()

    def shutdown(self, wait: bool = True) -> None:
        if self._sched.running:
            self._sched.shutdown(wait=wait)

    def next_run_ns(self) -> int | None:
        """The next scheduled check of any job, ns UTC."""
        times = [j.next_run_time for j in self._sched.get_jobs() if j.next_run_time]
        return int(min(times).timestamp() * 1e9) if times else None

    def run_shift(self, name: str) -> None:
        """The job of shift ``name``: every camera, stamped with the shift's instant."""
        shift_ns = last_fire_before([self.triggers[name]], self.clock())
        log.info("shift %s starts (scheduled %s)", name, _iso(shift_ns))
        self.run_all(Trigger.SCHEDULE, shift_ns)

    def run_all(self, trigger: Trigger, shift_ns: int | None) -> None:
        """One check of every camera (never raises)."""
        for runner in self.runners:
            self._run(runner, trigger, shift_ns if shift_ns is not None else self.clock())

    def _run(self, runner: CheckRunner, trigger: Trigger, shift_ns: int | None) -> None:
        try:
            runner.run(trigger, shift_ns=shift_ns)
        except Exception:  # a bug must not stop the shift checks of the other cameras
            log.exception("check of camera %s crashed; the scheduler goes on", runner.cfg.serial)

    def missed(self) -> list[tuple[CheckRunner, int]]:
        """Cameras whose last check finished before the last scheduled shift (and that shift)."""
        if self.check_every_s is not None or not self.triggers:
            return []
        shift_ns = last_fire_before(list(self.triggers.values()), self.clock())
        if shift_ns is None:
            return []
        out = []
        for runner in self.runners:
            try:
                last = last_check(runner.registry.engine, runner.cfg.serial)
            except DB_ERRORS as exc:
                log.warning(
                    "catch-up: cannot read the last check of %s: %s", runner.cfg.serial, exc
                )
                continue
            if last is None or last.finished_ns < shift_ns:
                out.append((runner, shift_ns))
        return out

    def catch_up(self) -> int:
        """Run each missed shift check once (trigger ``catch-up``); returns how many ran."""
        todo = self.missed()
        for runner, shift_ns in todo:
            log.info(
                "camera %s missed the shift of %s: catching up", runner.cfg.serial, _iso(shift_ns)
            )
            self._run(runner, Trigger.CATCH_UP, shift_ns)
        return len(todo)


def _iso(t_ns: int | None) -> str:
    if t_ns is None:
        return "-"
    return datetime.fromtimestamp(t_ns / 1e9, UTC).isoformat(timespec="seconds")
