"""Retention of finished pick-log files by age and a size budget (oldest first).

Only finished ``*.mcap`` files are deleted, never the open ``*.mcap.active``. Age is taken from the
file's modification time (when it was finished).

The size budget of the finished files is the smallest of: ``max_total_bytes`` (an explicit cap),
``disk_fraction`` of the file system holding the directory, and what leaves ``min_free_bytes``
free on that file system (the log never eats the last few GB, whoever else fills the disk). The
file system is measured at every pass (``disk_usage``: :func:`shutil.disk_usage`, injectable).
"""

from __future__ import annotations

import logging
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, Protocol

__all__ = ["DiskUsage", "Retention", "RetentionPass", "apply_retention", "retention_pass"]

log = logging.getLogger(__name__)


class DiskUsage(Protocol):
    """What :func:`shutil.disk_usage` returns (bytes)."""

    @property
    def total(self) -> int: ...
    @property
    def free(self) -> int: ...


@dataclass(frozen=True)
class Retention:
    """Keep files younger than ``max_age_s`` within the size budget (module docstring);
    ``None``: no such limit."""

    max_age_s: float | None = 90 * 24 * 3600.0
    max_total_bytes: int | None = None
    disk_fraction: float | None = None
    min_free_bytes: int = 0

    def budget_bytes(self, finished_bytes: int, usage: DiskUsage) -> int | None:
        """The bytes the finished files may hold now, given ``finished_bytes`` of them and the
        file system's ``usage``; ``None``: no size limit."""
        caps = []
        if self.max_total_bytes is not None:
            caps.append(self.max_total_bytes)
        if self.disk_fraction is not None:
            caps.append(int(self.disk_fraction * usage.total))
        if self.min_free_bytes > 0:
            caps.append(max(0, finished_bytes + usage.free - self.min_free_bytes))
        return min(caps) if caps else None


class _File(NamedTuple):
    mtime_ns: int
    name: str
    path: Path
    size: int


@dataclass
class RetentionPass:
    """One pass: what was deleted, the budget (``None``: none) and the bytes kept, the open
    file's included (``used_bytes``), and the write rate seen in the files kept."""

    deleted: list[Path] = field(default_factory=list)
    budget_bytes: int | None = None
    used_bytes: int = 0
    finished_bytes: int = 0
    rate_bytes_per_s: float | None = None  # None: less than an hour of files to tell


MIN_RATE_SPAN_S = 3600.0
"""The rate is estimated from at least this much history (less says nothing about a day)."""


def _scan(directory: Path, pattern: str) -> list[_File]:
    files = []
    for p in directory.glob(pattern):
        try:
            st = p.stat()
        except FileNotFoundError:
            continue
        files.append(_File(st.st_mtime_ns, p.name, p, st.st_size))
    return sorted(files)


def _rate(files: list[_File], active_bytes: int, now_ns: int) -> float | None:
    """Bytes per second written since the oldest file was finished: every later file and the
    open one were written in that span (the oldest file's own start is unknown)."""
    if not files:
        return None
    span_s = (now_ns - files[0].mtime_ns) / 1e9
    if span_s < MIN_RATE_SPAN_S:
        return None
    return (sum(f.size for f in files[1:]) + active_bytes) / span_s


def retention_pass(
    directory: Path,
    policy: Retention,
    now_ns: int,
    disk_usage: Callable[[Path], DiskUsage] = shutil.disk_usage,
) -> RetentionPass:
    """Delete finished files beyond ``policy`` (oldest first); say what is left."""
    files = _scan(directory, "*.mcap")
    active = sum(f.size for f in _scan(directory, "*.mcap.active"))
    total = sum(f.size for f in files)
    budget = None
    if policy.max_total_bytes is not None or policy.disk_fraction or policy.min_free_bytes:
        budget = policy.budget_bytes(total, disk_usage(directory))
    out = RetentionPass(budget_bytes=budget)
    for f in files:
        too_old = policy.max_age_s is not None and now_ns - f.mtime_ns > policy.max_age_s * 1e9
        too_big = budget is not None and total > budget
        if not (too_old or too_big):
            continue
        try:
            f.path.unlink()
        except FileNotFoundError:
            continue
        except OSError as exc:
            log.error("pick log retention: cannot delete %s: %s", f.path, exc)
            continue
        total -= f.size
        out.deleted.append(f.path)
        log.info("pick log retention: deleted %s (%s)", f.path, "age" if too_old else "size budget")
    out.used_bytes = total + active
    out.finished_bytes = total
    out.rate_bytes_per_s = _rate(files, active, now_ns)  # before deleting: the longest history
    return out


def apply_retention(directory: Path, policy: Retention, now_ns: int) -> list[Path]:
    """Delete finished files beyond ``policy``; return what was deleted."""
    return retention_pass(directory, policy, now_ns).deleted
