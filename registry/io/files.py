"""Reading the user's input files with bounds: regular files only, and a size limit per format.

``register FILE`` once read whatever FILE named: a symlink to ``/dev/zero`` grew to 23 GB before
the kernel killed the process, and a FIFO blocks for ever. Every text file calwatch reads from a
path goes through :func:`read_text_bounded`: it opens without blocking, refuses anything but a
regular file (naming what it is), refuses a file over its format's limit (stating the limit)
and never reads more than the limit, even from a file that grows while it is read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from registry.errors import InvalidArtefactFile
from registry.io.formats import FileFormat

__all__ = [
    "DATASET_YAML_LIMIT",
    "FORMAT_LIMITS",
    "INTRINSICS_FILE_LIMIT",
    "POSE_FILE_LIMIT",
    "describe_size",
    "read_text_bounded",
]

MiB = 1 << 20

# Calibration files are a few kB (a calwatch JSON with 1000 per-view errors is ~30 kB): the
# limits leave two orders of magnitude of room and still stop a runaway read at once.
FORMAT_LIMITS: dict[FileFormat, int] = {
    FileFormat.CALWATCH_JSON: 4 * MiB,
    FileFormat.CAMERA_INFO: 4 * MiB,
    FileFormat.OPENCV: 4 * MiB,
    FileFormat.OPENCV_JSON: 4 * MiB,
    FileFormat.TF: 64 * 1024,
    FileFormat.POSE: 1 * MiB,
    FileFormat.EASY_HANDEYE: 1 * MiB,
    FileFormat.MOVEIT: 1 * MiB,
    FileFormat.ROS2_LAUNCH: 1 * MiB,
}
"""Largest file, bytes, read for each interchange format."""

POSE_FILE_LIMIT = 16 * MiB
"""Largest robot pose file (one row per pose; 100,000 rows of a 4x4 matrix fit)."""

INTRINSICS_FILE_LIMIT = 4 * MiB
"""Largest intrinsics file (calwatch JSON, camera_info, OpenCV FileStorage)."""

DATASET_YAML_LIMIT = 4 * MiB
"""Largest YAML file of a ROS-Industrial dataset (``cal_data.yaml``, ``poses/N.yaml``)."""

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def describe_size(n_bytes: int) -> str:
    """``n_bytes`` for messages: ``512 bytes``, ``64 KiB``, ``4 MiB``, ``23.0 GiB``."""
    for unit, size in (("GiB", 1 << 30), ("MiB", MiB), ("KiB", 1024)):
        if n_bytes >= size:
            value = n_bytes / size
            return f"{value:.0f} {unit}" if value == int(value) else f"{value:.1f} {unit}"
    return f"{n_bytes} bytes"


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def read_text_bounded(path: str | Path, limit_bytes: int, what: str) -> str:
    """The UTF-8 text of regular file ``path``, at most ``limit_bytes`` long.

    ``what`` names the kind of file in messages (``"calwatch-json file"``). Raises
    :class:`~registry.errors.InvalidArtefactFile` naming the path and the problem: missing,
    unreadable, not a regular file, over the limit, not UTF-8.
    """
    p = str(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused just below).
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as exc:
        raise InvalidArtefactFile(p, f"cannot open the {what}: {exc.strerror}") from exc
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise InvalidArtefactFile(
                p, f"it is {_kind(info.st_mode)}, not a regular file: a {what} must be a file"
            )
        limit = describe_size(limit_bytes)
        if info.st_size > limit_bytes:
            raise InvalidArtefactFile(
                p, f"it is {describe_size(info.st_size)}, over the {limit} limit for a {what}"
            )
        try:
            data = f.read(limit_bytes + 1)
        except OSError as exc:
            raise InvalidArtefactFile(p, f"cannot read the {what}: {exc.strerror}") from exc
    if len(data) > limit_bytes:
        raise InvalidArtefactFile(p, f"it grew past the {limit} limit for a {what} while read")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidArtefactFile(p, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
