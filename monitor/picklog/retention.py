"""Retention of finished pick-log files by age and total size (oldest first).

Only finished ``*.mcap`` files are deleted, never the open ``*.mcap.active``. Age is taken from the
file's modification time (when it was finished).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Retention", "apply_retention"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Retention:
    """Keep files younger than ``max_age_s`` and at most ``max_total_bytes`` of them
    (``None``: no limit)."""

    max_age_s: float | None = 90 * 24 * 3600.0
    max_total_bytes: int | None = None


def apply_retention(directory: Path, policy: Retention, now_ns: int) -> list[Path]:
    """Delete finished files beyond ``policy``; return what was deleted."""
    files = []
    for p in directory.glob("*.mcap"):
        try:
            st = p.stat()
        except FileNotFoundError:
            continue
        files.append((st.st_mtime_ns, p.name, p, st.st_size))
    files.sort()
    deleted: list[Path] = []
    total = sum(f[3] for f in files)
    for mtime_ns, _, p, size in files:
        too_old = policy.max_age_s is not None and now_ns - mtime_ns > policy.max_age_s * 1e9
        too_big = policy.max_total_bytes is not None and total > policy.max_total_bytes
        if not (too_old or too_big):
            continue
        try:
            p.unlink()
        except FileNotFoundError:
            continue
        total -= size
        deleted.append(p)
        log.info("pick log retention: deleted %s (%s)", p, "age" if too_old else "total size")
    return deleted
