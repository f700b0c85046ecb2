"""Fault suite: input files that are not files, or far too big.

``register FILE`` read whatever FILE named: a symlink to ``/dev/zero`` reached 23 GB of memory
before the kernel killed calwatch, and a FIFO without a writer blocks for ever. Every reader of
a user's file path (register's FILE, robot pose files and folders, intrinsics files, the
ROS-Industrial dataset's YAML) takes regular files only, up to a stated size.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from registry.core.poses import PoseFormat
from registry.errors import InvalidArtefactFile
from registry.io.calwatch_json import dump_artefact
from registry.io.intrinsics_file import load_intrinsics_file
from registry.io.poses import read_pose_dir, read_pose_file
from registry.io.ros_industrial import read_ros_industrial_dataset
from tests.cli.helpers import calwatch
from tests.registry import factories as f
from tests.registry.dbs import snapshot

REPO = Path(__file__).resolve().parents[2]
KEYF = ["--camera", f.CAMERA, "--lens", f.LENS]
MEMORY_CAP = 2 << 30  # the child gets 2 GiB of address space: an unbounded read dies, not us


def _cap_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def _register_in_child(url: str, file: Path) -> subprocess.CompletedProcess[str]:
    """``calwatch register intrinsics FILE`` in a child process, capped at 2 GiB and 60 s."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "cli", "--db", url, "register", "intrinsics", *KEYF, str(file)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
        preexec_fn=_cap_memory,
    )


def test_register_refuses_a_symlink_to_dev_zero(tmp_path: Path) -> None:
    """Fault: ``register`` of a symlink to ``/dev/zero`` (endless). Must hold: exit 1 at once
    (in a child capped at 2 GiB and 60 s) naming the path and what it is; nothing is written
    (the file is refused before the registry opens: the new registry is not even created)."""
    db = tmp_path / "new" / "calwatch.db"
    zero = tmp_path / "i.json"
    zero.symlink_to("/dev/zero")
    r = _register_in_child(f"sqlite:///{db}", zero)
    assert r.returncode == 1, (r.returncode, r.stderr[-500:])
    assert f"cannot read {zero}: it is a character device, not a regular file" in r.stderr
    assert not db.parent.exists()


def test_register_refuses_a_fifo_without_blocking(tmp_path: Path) -> None:
    """Fault: ``register`` of a FIFO nobody writes to (a plain open blocks for ever). Must
    hold: it returns within 30 s with exit 1 naming the path as a FIFO."""
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    db = tmp_path / "new" / "calwatch.db"
    result: list[Any] = []
    worker = threading.Thread(
        target=lambda: result.append(
            calwatch("--db", f"sqlite:///{db}", "register", "intrinsics", *KEYF, str(fifo))
        ),
        daemon=True,
    )
    worker.start()
    worker.join(timeout=30)
    if worker.is_alive():  # blocked in open(): give it a writer so the thread can end
        with fifo.open("w"):
            pass
        worker.join(timeout=30)
        pytest.fail("register blocked on a FIFO")
    r = result[0]
    assert r.code == 1 and f"cannot read {fifo}: it is a FIFO (named pipe)" in r.err, r.err
    assert not db.parent.exists()


def test_register_refuses_a_file_over_its_format_limit(migrated_url: str, tmp_path: Path) -> None:
    """Fault: a valid calwatch JSON padded to 5 MiB. Must hold: exit 1 stating the file's size
    and the 4 MiB limit of the format; nothing registered."""
    src = tmp_path / "i.json"
    src.write_text(dump_artefact(f.intrinsics()) + " " * (5 << 20))
    before = snapshot(migrated_url)
    r = calwatch("--db", migrated_url, "register", "intrinsics", *KEYF, str(src))
    assert r.code == 1, (r.out, r.err)
    assert "it is 5.0 MiB, over the 4 MiB limit for a calwatch-json file" in r.err, r.err
    assert snapshot(migrated_url) == before


def _dataset(root: Path, cal_data: Path) -> Path:
    """A ROS-Industrial dataset folder whose cal_data.yaml is (a link to) ``cal_data``."""
    root.mkdir(exist_ok=True)
    (root / "cal_data.yaml").unlink(missing_ok=True)
    (root / "cal_data.yaml").symlink_to(cal_data)
    return root


READERS: dict[str, tuple[str, Callable[[Path], Any], str]] = {
    # name: (file name, how it is read, the limit stated)
    "pose file": ("poses.csv", lambda p: read_pose_file(p, PoseFormat.from_name("ur")), "16 MiB"),
    "pose folder": (
        "dir/000.csv",
        lambda p: read_pose_dir(p.parent, PoseFormat.from_name("ur")),
        "1 MiB",
    ),
    "intrinsics file": ("camera.yml", load_intrinsics_file, "4 MiB"),
    "ROS-Industrial dataset": (
        "cal_data.yaml",
        lambda p: read_ros_industrial_dataset(_dataset(p.parent / "set", p)),
        "4 MiB",
    ),
}


@pytest.mark.parametrize("reader", READERS)
def test_every_file_reader_refuses_devices_and_oversized_files(reader: str, tmp_path: Path) -> None:
    """Fault: each reader of a user's file given a symlink to a device (``/dev/null``, so the
    unfixed code reads nothing rather than forever) and a 64 MiB sparse file. Must hold: a
    message naming the path and the device / the stated size limit."""
    name, read, limit = READERS[reader]
    path = tmp_path / name
    path.parent.mkdir(exist_ok=True)
    if reader != "pose folder":  # a folder's listing skips what is not a file
        path.symlink_to("/dev/null")
        with pytest.raises(InvalidArtefactFile, match="it is a character device, not a regular"):
            read(path)
        path.unlink()
    with path.open("wb") as out:
        out.truncate(64 << 20)
    with pytest.raises(InvalidArtefactFile, match=f"it is 64 MiB, over the {limit} limit"):
        read(path)
