"""Fault suite: ``export -o PATH`` to paths that cannot take a file.

Before, ``-o ''`` printed ``[Errno 16] Device or resource busy: '...tmp' -> '.'``, ``-o /proc/x``
a bare ``[Errno 2]``, and (run as root) ``-o /dev/full`` replaced the device node with a text
file. Each must be a message naming the path and the reason, exit 1, and nothing written.
"""

from __future__ import annotations

import os
import stat
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.registry import factories as f

EXPORT = ["export", "hand-eye", "--camera", f.CAMERA, "--lens", f.LENS, "--format", "tf"]


@pytest.fixture
def url(tmp_path: Path) -> str:
    """A SQLite registry with an active hand-eye (what is exported does not matter here)."""
    from registry.db import migrate
    from registry.db.engine import make_engine

    url = f"sqlite:///{tmp_path}/r.db"
    engine = make_engine(url)
    migrate.upgrade(engine)
    engine.dispose()
    with Registry.open(url) as reg:
        reg.register(f.intrinsics())
        reg.register(f.hand_eye())
    return url


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.parametrize(
    ("out", "reason"),
    [
        ("", "cannot write '': the path is empty: give a file name"),
        ("/proc/x", "cannot write /proc/x: cannot create a file in /proc (No such file"),
        ("{tmp}/missing/x.tf", "cannot write {tmp}/missing/x.tf: the folder {tmp}/missing does"),
        ("{tmp}/r.db/x.tf", "cannot write {tmp}/r.db/x.tf: {tmp}/r.db is not a folder"),
    ],
)
def test_unwritable_paths_are_named_with_the_reason(
    url: str, tmp_path: Path, out: str, reason: str
) -> None:
    """Fault: ``-o ''``, ``-o /proc/x``, a missing folder, a file used as a folder. Must hold:
    exit 1, one line naming the path and the reason (no errno text), nothing written."""
    r = calwatch("--db", url, *EXPORT, "-o", out.format(tmp=tmp_path))
    assert r.code == 1, (r.out, r.err)
    assert r.err.startswith(f"calwatch: error: {reason.format(tmp=tmp_path)}"), r.err
    assert "nothing was written" in r.err and "Errno" not in r.err
    assert len(r.err.splitlines()) == 1 and r.out == ""
    assert _leftovers(tmp_path) == []


def test_a_device_or_fifo_in_the_way_is_never_replaced(url: str, tmp_path: Path) -> None:
    """Fault: ``-o`` naming a character device (a /dev/null node made here, so that the unfixed
    code replaces a harmless copy) and a FIFO. Must hold: exit 1 naming what is in the way; the
    device and the FIFO are still there, unchanged."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    targets = [(fifo, "a FIFO (named pipe)", stat.S_ISFIFO)]
    node = tmp_path / "null"
    try:
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        targets.append((node, "a character device", stat.S_ISCHR))
    except PermissionError:
        pass  # not root: the FIFO stands for every non-regular file
    for path, kind, still in targets:
        r = calwatch("--db", url, *EXPORT, "-o", str(path))
        assert r.code == 1 and f"cannot write {path}: it is {kind}" in r.err, r.err
        assert still(path.lstat().st_mode), f"{path} was replaced"
    assert _leftovers(tmp_path) == []


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A 64 KiB tmpfs, filled: writes fail with ENOSPC (root only; skipped elsewhere)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
        capture_output=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.decode().strip()})")
    try:
        (mnt / "old.tf").write_text("the previous export\n")
        with (mnt / "filler").open("wb") as filler:
            try:
                filler.write(b"\0" * (128 << 10))
                filler.flush()
            except OSError:
                pass  # full now
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def test_disk_full_leaves_the_old_file_and_no_temporary(url: str, full_disk: Path) -> None:
    """Fault: exporting over an existing file on a full file system (ENOSPC part-way). Must
    hold: exit 1 naming the path and "No space left on device"; the old file is intact and no
    temporary file is left."""
    target = full_disk / "old.tf"
    r = calwatch("--db", url, "export", "hand-eye", "--camera", f.CAMERA, "--lens", f.LENS,
                 "--format", "calwatch-json", "-o", str(target))  # fmt: skip
    assert r.code == 1, (r.out, r.err)
    assert f"cannot write {target}: No space left on device; nothing was written" in r.err, r.err
    assert target.read_text() == "the previous export\n"
    assert _leftovers(full_disk) == []
