"""One writer per pick-log directory: an advisory ``flock`` held for the logger's lifetime.

A second logger on the same directory would repair (truncate!) the first one's open file at its
start-up. The lock file records the holder's pid for the error message; the kernel releases the
lock when the holder dies, even by SIGKILL, so a crash never leaves the directory locked.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from monitor.picklog.errors import PickLogWriteError

__all__ = ["LOCK_NAME", "DirectoryLock", "directory_in_use"]

LOCK_NAME = ".picklog.lock"


class DirectoryLock:
    """Hold the writer lock of ``directory`` (a context manager; :meth:`release` is idempotent)."""

    def __init__(self, directory: Path) -> None:
        self.path = directory / LOCK_NAME
        try:
            self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise PickLogWriteError(str(directory), exc.strerror or str(exc)) from exc
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            self._fd = None
            raise PickLogWriteError(
                str(directory), f"another pick logger writes here (pid {holder})"
            ) from exc
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None

    def __enter__(self) -> DirectoryLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def directory_in_use(directory: Path) -> bool:
    """True while a live pick logger holds ``directory``'s lock."""
    path = directory / LOCK_NAME
    if not path.exists():
        return False
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False
