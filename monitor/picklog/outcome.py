"""What :meth:`PickLogger.log` did with a pick, and where a written pick is (the index's row)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

__all__ = ["LogOutcome", "PickIndexEntry"]


class LogOutcome(StrEnum):
    """What :meth:`PickLogger.log` did with a pick."""

    QUEUED = "queued"
    FRAME_DROPPED = "frame-dropped"  # queued without its frame: too many frames pending
    DROPPED = "dropped"  # not queued: the queue is full (counted); retry later
    DUPLICATE = "duplicate"  # not queued: this camera logged this pick id already
    NOT_WRITABLE = "not-writable"  # not queued: the log cannot write (disk full); retry later


@dataclass(frozen=True)
class PickIndexEntry:
    """Where a written pick is: what the registry's pick index stores (DB-backed review)."""

    pick_id: str
    camera_serial: str
    time_ns: int
    outcome: str
    inliers: int
    path: Path  # the finished (``.mcap``) name of the file
    sequence: int  # the MCAP message ``sequence`` of the pick's messages in that file
    reprojection_rms_px: float | None = None  # None when the vision app gave none
