"""Keep the pick log on the calibration active when each pick is logged.

Before a pick is logged, :class:`CalibrationFollower` asks the registry for its change mark
(:meth:`Registry.last_event_id`: the newest event id, one lookup in the primary key's index;
every register, activate, rollback and confirm moves it) and, when it moved, reloads the
calibration synchronously, so the pick that follows ``calwatch activate`` / ``rollback`` /
``register --activate`` is logged with the new versions and ``T_base_cam``.

Never blocking or losing a pick: when the registry cannot be asked (database down, a reload
failing) the pick is logged with the calibration loaded before, counted on
``calwatch_pick_calibration_unchecked_total``, and the registry is asked again only after
``retry_s`` (a warning when it starts, an info line when the registry answers again). A pick
that waits more than ``wait_s`` for another thread's reload (a database that hangs) is logged
the same way. The daemon's refresh (every watchdog interval) reloads with ``force``: a safety net
for an event whose id committed behind a newer one (PostgreSQL sequences are not commit-ordered).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from prometheus_client import CollectorRegistry, Counter

from monitor.check.store import DB_ERRORS
from registry.store import Registry

__all__ = ["RETRY_S", "WAIT_S", "CalibrationFollower"]

log = logging.getLogger(__name__)

RETRY_S = 1.0
"""After a database error, how long picks go on with the last calibration before asking again."""

WAIT_S = 0.5
"""How long a pick waits for another thread's reload before it is logged with the last one."""


class CalibrationFollower:
    """Call ``reload`` whenever the registry's change mark moved since the last reload.

    ``reload`` loads the calibration and hands it over; it raises a database error (``DB_ERRORS``)
    when it cannot load, which keeps the last calibration (and the old mark). ``monotonic`` is
    the clock of ``retry_s`` (seconds).
    """

    def __init__(
        self,
        registry: Registry,
        reload: Callable[[], None],
        metrics_registry: CollectorRegistry,
        *,
        retry_s: float = RETRY_S,
        wait_s: float = WAIT_S,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.registry = registry
        self._reload = reload
        self._retry_s = retry_s
        self._wait_s = wait_s
        self._monotonic = monotonic
        self._lock = threading.Lock()  # one reload at a time, in mark order
        self._mark: int | None = None
        self._loaded = False
        self._retry_at: float | None = None  # while set, the registry is not asked before it
        self.unchecked = Counter(
            "calwatch_pick_calibration_unchecked",
            "Picks logged with the calibration loaded before because the registry could not be "
            "asked whether it changed (database unreachable or slow)",
            registry=metrics_registry,
        )

    def follow(self, *, force: bool = False, strict: bool = False) -> bool:
        """Reload when the mark moved (``force``: in any case); ``False`` when the registry
        could not be asked and the last calibration stays (counted unless ``force``: a pick
        asks without it). ``strict`` raises the database error instead (start-up) and waits for
        another thread's reload however long it takes."""
        if not strict and not force:
            retry_at = self._retry_at
            if retry_at is not None and self._monotonic() < retry_at:
                self.unchecked.inc()
                return False
        if not self._lock.acquire(timeout=-1 if strict else self._wait_s):
            self._unchecked(force, f"a reload took over {self._wait_s:.1f} s")
            return False
        try:
            mark = self.registry.last_event_id()
            if force or not self._loaded or mark != self._mark:
                self._reload()
                self._mark, self._loaded = mark, True
        except DB_ERRORS as exc:
            if strict:
                raise
            self._unchecked(force, str(exc).splitlines()[0])
            return False
        finally:
            self._lock.release()
        if self._retry_at is not None:
            self._retry_at = None
            log.info("pick log: the registry answers again; picks follow the active calibration")
        return True

    def _unchecked(self, force: bool, problem: str) -> None:
        if self._retry_at is None:
            log.warning(
                "pick log: the registry cannot be asked for the active calibration (%s); picks "
                "are logged with the one loaded before, asking again every %.1f s",
                problem,
                self._retry_s,
            )
        self._retry_at = self._monotonic() + self._retry_s
        if not force:
            self.unchecked.inc()
