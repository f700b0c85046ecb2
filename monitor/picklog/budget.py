"""The pick log's retention passes and its size-budget metrics (``PickLogger`` runs one).

A pass deletes what :class:`~monitor.picklog.retention.Retention` says, tells the removal sink
(the pick index marks the rows of deleted files), and exports the budget, the bytes used, how long
the budget holds at the current write rate and whether that is shorter than the retention age (a
warning is logged when it becomes so: at start-up, or later as the rate grows).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from pathlib import Path

from monitor.picklog.metrics import PickLogMetrics
from monitor.picklog.retention import DiskUsage, Retention, RetentionPass, retention_pass

__all__ = ["RetentionRunner"]

log = logging.getLogger(__name__)


class RetentionRunner:
    """Retention passes over ``directory`` with their metrics; ``clock``: ns UTC."""

    def __init__(
        self,
        directory: Path,
        policy: Retention,
        metrics: PickLogMetrics,
        clock: Callable[[], int],
        removal_sink: Callable[[list[Path], int], None] | None,
        disk_usage: Callable[[Path], DiskUsage],
    ) -> None:
        self.directory = directory
        self.policy = policy
        self.metrics = metrics
        self.clock = clock
        self.removal_sink = removal_sink
        self.disk_usage = disk_usage
        self.finished_bytes = 0
        self.short = False

    def run(self) -> RetentionPass | None:
        """One pass; ``None`` when the directory cannot be listed (the next pass retries)."""
        now = self.clock()
        try:
            done = retention_pass(self.directory, self.policy, now, self.disk_usage)
        except OSError as exc:
            log.error("pick log retention: %s: %s", self.directory, exc)
            return None
        self.finished_bytes = done.finished_bytes
        self._export(done)
        if done.deleted and self.removal_sink is not None:
            try:
                self.removal_sink(done.deleted, now)
            except Exception:  # `review reindex` marks them too; the files are gone either way
                log.exception("pick log: removal sink failed for %d files", len(done.deleted))
        return done

    def set_open_bytes(self, n: int) -> None:
        """The open file holds ``n`` bytes now (between passes: the used-bytes gauge)."""
        self.metrics.used_bytes.set(self.finished_bytes + n)

    def _export(self, done: RetentionPass) -> None:
        m = self.metrics
        budget, rate = done.budget_bytes, done.rate_bytes_per_s
        max_age = self.policy.max_age_s
        m.budget_bytes.set(math.nan if budget is None else budget)
        m.used_bytes.set(done.used_bytes)
        horizon = math.nan if budget is None or not rate else budget / rate
        m.budget_horizon.set(horizon)
        # keeping forever: any finite budget runs out; NaN (unknown) compares False: not short
        short = budget is not None and bool(rate) if max_age is None else horizon < max_age
        m.budget_short.set(int(short))
        if short and not self.short:
            log.warning(
                "pick log: the size budget (%.3g GB) holds %.1f days at the current rate "
                "(%.3g GB/day), less than the retention age (%s): picks will be deleted by size "
                "before that age (raise the budget, or keep fewer frames: [picklog] frame_policy)",
                (budget or 0) / 1e9,
                horizon / 86400,
                (rate or 0) * 86400 / 1e9,
                "keep forever" if max_age is None else f"{max_age / 86400:.1f} days",
            )
        self.short = short
