"""Retention by age and total size deletes finished files oldest first, never the open one."""

from __future__ import annotations

import os
from pathlib import Path

from monitor.picklog import Retention, apply_retention

DAY_NS = 86_400 * 10**9


def make(d: Path, name: str, size: int, mtime_ns: int) -> Path:
    p = d / name
    p.write_bytes(b"x" * size)
    os.utime(p, ns=(mtime_ns, mtime_ns))
    return p


def test_by_age_and_by_total_size(tmp_path: Path) -> None:
    now = 100 * DAY_NS
    a = make(tmp_path, "a.mcap", 100, now - 40 * DAY_NS)
    b = make(tmp_path, "b.mcap", 100, now - 20 * DAY_NS)
    c = make(tmp_path, "c.mcap", 100, now - 10 * DAY_NS)
    d = make(tmp_path, "d.mcap", 100, now - 1 * DAY_NS)
    active = make(tmp_path, "e.mcap.active", 10_000, now - 90 * DAY_NS)
    assert apply_retention(tmp_path, Retention(max_age_s=30 * 86_400), now) == [a]
    assert apply_retention(tmp_path, Retention(max_age_s=None, max_total_bytes=250), now) == [b]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.mcap", "d.mcap", "e.mcap.active"]
    assert apply_retention(tmp_path, Retention(max_age_s=None), now) == []
    assert c.exists() and d.exists() and active.exists()
