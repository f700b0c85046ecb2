"""Prometheus metrics of the pick log, on an injected ``CollectorRegistry``.

Labels are bounded: camera serial and a small ``reason`` enum; never pick ids or versions.
"""

from __future__ import annotations

from enum import StrEnum

from prometheus_client import CollectorRegistry, Counter, Gauge

__all__ = ["DropReason", "PickLogMetrics"]


class DropReason(StrEnum):
    OVERLOAD = "overload"  # frame: too many frames queued; pick: queue full
    WRITE_ERROR = "write_error"  # the file or directory could not be written
    ENCODE_ERROR = "encode_error"  # the encoder rejected the frame
    LATE = "late"  # frame: not encoded within max_frame_wait_s of log()
    INVALID = "invalid"  # pick: a value its file could not hold (that pick only)


class PickLogMetrics:
    def __init__(self, registry: CollectorRegistry) -> None:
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
