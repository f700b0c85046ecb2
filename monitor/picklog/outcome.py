"""What :meth:`PickLogger.log` did with a pick."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["LogOutcome"]


class LogOutcome(StrEnum):
    """What :meth:`PickLogger.log` did with a pick."""

    QUEUED = "queued"
    FRAME_DROPPED = "frame-dropped"  # queued without its frame: too many frames pending
    DROPPED = "dropped"  # not queued: the queue is full (counted); retry later
    DUPLICATE = "duplicate"  # not queued: this camera logged this pick id already
    NOT_WRITABLE = "not-writable"  # not queued: the log cannot write (disk full); retry later
