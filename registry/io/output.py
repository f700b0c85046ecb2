"""Writing an output file atomically, or not at all, with a message naming the path and why.

``export -o PATH`` wrote through a temporary file and a rename, but let the operating system's
errno text through (``[Errno 16] Device or resource busy: '...tmp' -> '.'`` for ``-o ''``) and,
run as root, replaced a device node such as ``/dev/full`` with a text file. Here every way a
path can be wrong is named before anything is written, and a failure part-way (disk full)
leaves neither a partial file nor the temporary one behind.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from registry.errors import OutputRefused

__all__ = ["write_text_atomic"]

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def _check_target(text_path: str) -> Path:
    if not text_path.strip():
        raise OutputRefused(repr(text_path), "the path is empty: give a file name")
    path = Path(text_path)
    try:
        info = path.stat()
    except (FileNotFoundError, NotADirectoryError):
        info = None  # a new file; a parent that is no folder is named below
    except OSError as exc:
        raise OutputRefused(text_path, exc.strerror or type(exc).__name__) from exc
    if info is not None and not stat.S_ISREG(info.st_mode):
        kind = next((name for test, name in _KINDS if test(info.st_mode)), "not a regular file")
        raise OutputRefused(text_path, f"it is {kind}; only a regular file is written")
    folder = path.parent
    if not folder.exists():
        raise OutputRefused(text_path, f"the folder {folder} does not exist")
    if not folder.is_dir():
        raise OutputRefused(text_path, f"{folder} is not a folder")
    return path


def write_text_atomic(text_path: str, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``text_path`` through a temporary file in the same folder,
    fsync and rename: readers see the old file or the whole new one, never half.

    Raises :class:`~registry.errors.OutputRefused` naming the path and the reason (empty path,
    missing folder, a device or directory in the way, no permission, disk full); nothing is left
    behind then. The file gets the usual mode for new files (0666 less the umask).
    """
    path = _check_target(text_path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputRefused(
            text_path, f"cannot create a file in {path.parent} ({exc.strerror})"
        ) from exc
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OutputRefused(text_path, exc.strerror or type(exc).__name__) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
