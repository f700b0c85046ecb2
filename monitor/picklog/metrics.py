"""Prometheus metrics of the pick log, on an injected ``CollectorRegistry``.

Labels are bounded: camera serial and a small ``reason`` enum; never pick ids or versions.
Every labelled counter of a camera the logger knows is exported at 0 from the start
(:meth:`PickLogMetrics.add_cameras`): a series that first appears with its first increment has
no earlier sample, and ``increase()`` over it is empty, so an alert on it would miss a one-off
burst (the alert rules cover series that appear later too).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from enum import StrEnum

from prometheus_client import CollectorRegistry, Counter, Gauge

__all__ = ["PICK_DROP_REASONS", "DropReason", "PickLogMetrics"]


class DropReason(StrEnum):
    OVERLOAD = "overload"  # frame: too many frames queued; pick: queue full
    WRITE_ERROR = "write_error"  # the file or directory could not be written
    ENCODE_ERROR = "encode_error"  # the encoder rejected the frame
    LATE = "late"  # frame: not encoded within max_frame_wait_s of log()
    INVALID = "invalid"  # pick: a value its file could not hold (that pick only)


PICK_DROP_REASONS = (DropReason.OVERLOAD, DropReason.WRITE_ERROR)
"""The reasons a whole pick is dropped (late and encode errors cost only the frame)."""


class PickLogMetrics:
    """The pick log's metrics on ``registry``; ``cameras``: serials to export at 0 now."""

    def __init__(self, registry: CollectorRegistry, cameras: Iterable[str] = ()) -> None:
        self.picks_logged = Counter(
            "calwatch_picks_logged",
            "Picks written to the pick log (all their messages).",
            ["camera"],
            registry=registry,
        )
        self.picks_dropped = Counter(
            "calwatch_picks_dropped",
            "Picks not written at all (queue full, log not writable, invalid value).",
            ["camera", "reason"],
            registry=registry,
        )
        self.picks_duplicate = Counter(
            "calwatch_picks_duplicate",
            "Picks refused because their camera logged the same pick id already (a retry).",
            ["camera"],
            registry=registry,
        )
        self.frames_dropped = Counter(
            "calwatch_pick_frames_dropped",
            "Frames dropped while the pick's metadata was kept (overload) or lost with it.",
            ["camera", "reason"],
            registry=registry,
        )
        self.frames_kept = Counter(
            "calwatch_pick_frames_kept",
            "Frames written with their pick (the frame policy kept them).",
            ["camera"],
            registry=registry,
        )
        self.frames_skipped = Counter(
            "calwatch_pick_frames_skipped",
            "Frames the frame policy did not keep (by design: not a drop; the pick is written).",
            ["camera"],
            registry=registry,
        )
        self.queue_depth = Gauge(
            "calwatch_pick_log_queue_depth",
            "Picks waiting to be encoded and written.",
            registry=registry,
        )
        self.write_errors = Counter(
            "calwatch_pick_log_write_errors",
            "Errors writing pick-log files (ENOSPC, EACCES, ...).",
            registry=registry,
        )
        self.writable = Gauge(
            "calwatch_pick_log_writable",
            "1 while the pick log writes files, 0 after a write error until a write succeeds.",
            registry=registry,
        )
        self.writable.set(1)
        self.budget_bytes = Gauge(
            "calwatch_pick_log_budget_bytes",
            "Size budget of the finished pick-log files now (explicit cap, fraction of the file "
            "system, free-space floor: the smallest); NaN: no size limit.",
            registry=registry,
        )
        self.used_bytes = Gauge(
            "calwatch_pick_log_used_bytes",
            "Bytes of pick-log files in the directory (finished and open).",
            registry=registry,
        )
        self.budget_horizon = Gauge(
            "calwatch_pick_log_budget_horizon_seconds",
            "How long the size budget holds picks at the current write rate; NaN: unknown (no "
            "budget, or less than an hour of files).",
            registry=registry,
        )
        self.budget_short = Gauge(
            "calwatch_pick_log_budget_short",
            "1 when the size budget cannot hold retention_max_age_s at the current rate (picks "
            "are deleted by size before they reach that age), else 0.",
            registry=registry,
        )
        for g in (self.budget_bytes, self.budget_horizon):
            g.set(math.nan)
        self.add_cameras(cameras)

    def add_cameras(self, cameras: Iterable[str]) -> None:
        """Export every labelled counter of each camera in ``cameras`` (0 until it counts;
        idempotent)."""
        for camera in cameras:
            self.picks_logged.labels(camera)
            self.picks_duplicate.labels(camera)
            self.frames_kept.labels(camera)
            self.frames_skipped.labels(camera)
            for reason in PICK_DROP_REASONS:
                self.picks_dropped.labels(camera, reason.value)
            for reason in DropReason:
                self.frames_dropped.labels(camera, reason.value)
