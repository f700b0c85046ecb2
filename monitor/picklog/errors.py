"""Errors of the pick log, beside the tree of :mod:`registry.errors`.

::

    CalwatchError
    ├── InvalidInput (ValueError)
    │   └── InvalidPick                          a pick that cannot be logged (shape, camera, pose)
    └── PickLogError                             the pick log itself
        ├── PickLogClosed (RuntimeError)         log() after close()
        ├── PickLogWriteError (OSError)          directory or file not writable (ENOSPC, EACCES)
        └── CorruptMcapFile (ValueError)         a file that is not, or no longer, a readable MCAP
"""

from __future__ import annotations

from registry.errors import CalwatchError, InvalidInput

__all__ = ["CorruptMcapFile", "InvalidPick", "PickLogClosed", "PickLogError", "PickLogWriteError"]


class InvalidPick(InvalidInput):
    """A pick handed to the logger is malformed (array shape, unknown camera, missing pose)."""

    def __init__(self, pick_id: str, problem: str) -> None:
        self.pick_id = pick_id
        self.problem = problem
        super().__init__(f"cannot log pick {pick_id!r}: {problem}")


class PickLogError(CalwatchError):
    """Base of the pick-log errors."""


class PickLogClosed(PickLogError, RuntimeError):
    """The logger was closed; nothing more can be logged."""

    def __init__(self) -> None:
        super().__init__("the pick logger is closed")


class PickLogWriteError(PickLogError, OSError):
    """The pick-log directory or file cannot be written."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"cannot write the pick log at {path}: {problem}")

    def __str__(self) -> str:
        return f"cannot write the pick log at {self.path}: {self.problem}"


class CorruptMcapFile(PickLogError, ValueError):
    """A file is not a readable MCAP file (bad magic, torn record, CRC mismatch, decode error)."""

    def __init__(self, path: str, problem: str, offset: int | None = None) -> None:
        self.path = path
        self.problem = problem
        self.offset = offset
        where = f" at byte {offset}" if offset is not None else ""
        super().__init__(f"{path}: {problem}{where}")
