"""Errors of the pick log, beside the tree of :mod:`registry.errors`.

::

    CalwatchError
    ├── InvalidInput (ValueError)
    │   └── InvalidPick                          a pick that cannot be logged (shape, camera, pose)
    └── PickLogError                             the pick log itself
        ├── PickLogClosed (RuntimeError)         log() after close()
        ├── PickLogWriteError (OSError)          directory or file not writable (ENOSPC, EACCES)
        ├── PickNotWritten (ValueError)          one pick its file cannot hold (only it is lost)
        ├── RepairRefused (ValueError)           a file repair leaves alone (symlink, empty)
        ├── CorruptMcapFile (ValueError)         a file that is not, or no longer, a readable MCAP
        ├── DuplicatePick (ValueError)           a pick id indexed twice for one camera
        ├── AmbiguousPick (ValueError)           a pick id on several cameras: say which one
        ├── PickNotFound (LookupError)           no such pick in the index, or not in its file
        └── PickFileRemoved (LookupError)        the pick is indexed, its file is gone (retention)
"""

from __future__ import annotations

from registry.errors import CalwatchError, InvalidInput

__all__ = [
    "AmbiguousPick",
    "CorruptMcapFile",
    "DuplicatePick",
    "InvalidPick",
    "PickFileRemoved",
    "PickLogClosed",
    "PickLogError",
    "PickLogWriteError",
    "PickNotFound",
    "PickNotWritten",
    "RepairRefused",
]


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


class PickNotWritten(PickLogError, ValueError):
    """One pick could not be encoded into its file; the log goes on with the next pick."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"pick not written to {path}: {problem}")


class RepairRefused(PickLogError, ValueError):
    """A file that repair leaves alone: a symbolic link, or one that holds nothing to keep."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: not repaired: {problem}")


class CorruptMcapFile(PickLogError, ValueError):
    """A file is not a readable MCAP file (bad magic, torn record, CRC mismatch, decode error)."""

    def __init__(self, path: str, problem: str, offset: int | None = None) -> None:
        self.path = path
        self.problem = problem
        self.offset = offset
        where = f" at byte {offset}" if offset is not None else ""
        super().__init__(f"{path}: {problem}{where}")


class DuplicatePick(PickLogError, ValueError):
    """A second pick with the id of an indexed one on the same camera (both stay in the files)."""

    def __init__(self, camera: str, pick_id: str, path: str) -> None:
        self.camera = camera
        self.pick_id = pick_id
        self.path = path
        super().__init__(
            f"duplicate pick id {pick_id!r} for camera {camera!r} in {path}: the index keeps the "
            "first one; the pick is still in its file"
        )


class AmbiguousPick(PickLogError, ValueError):
    """A pick id indexed for several cameras, asked for without ``camera``."""

    def __init__(self, pick_id: str, cameras: list[str]) -> None:
        self.pick_id = pick_id
        self.cameras = cameras
        super().__init__(f"pick {pick_id!r} exists for cameras {', '.join(cameras)}: give --camera")


class PickNotFound(PickLogError, LookupError):
    """No pick of that id (and camera) in the index, or the indexed file no longer has it."""

    def __init__(self, pick_id: str, where: str) -> None:
        self.pick_id = pick_id
        self.where = where
        super().__init__(f"pick {pick_id!r} not found {where}")


class PickFileRemoved(PickLogError, LookupError):
    """The pick is in the index but its file is gone: ``by`` ``retention`` (the pick log deleted
    it) or ``missing`` (`review reindex` found it gone); ``on_utc``: when, ISO 8601 UTC."""

    def __init__(self, pick_id: str, file: str, by: str, on_utc: str) -> None:
        self.pick_id = pick_id
        self.file = file
        self.by = by
        self.on_utc = on_utc
        what = "removed by retention" if by == "retention" else "found missing by reindex"
        super().__init__(
            f"pick {pick_id!r}: its file {file} was {what} on {on_utc}; the index still has the "
            "pick's metadata (`review show`), not its frame or poses"
        )
