"""Disk full (a real 1 MiB tmpfs) and an unwritable directory (a read-only tmpfs): a clear error
and a metric, never a hung log(); writing resumes when space returns."""

from __future__ import annotations

import contextlib
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.picklog import PickLogger, PickLogWriteError, read_picks, repair_leftovers, verify_file
from tests.conftest import require_service
from tests.monitor.picklog import synth


@contextlib.contextmanager
def tmpfs(path: Path, options: str) -> Iterator[Path]:
    path.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    require_service(
        done.returncode == 0, f"cannot mount a tmpfs (needs root): {done.stderr.strip()}"
    )
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def metric(reg: CollectorRegistry, name: str, **labels: str) -> float:
    value = reg.get_sample_value(name, labels)
    return 0.0 if value is None else value


def test_disk_full_counts_errors_never_blocks_and_recovers(tmp_path: Path) -> None:
    rng = np.random.default_rng(31)
    with tmpfs(tmp_path / "small", "size=1m") as d:
        filler = d / "filler"
        filler.write_bytes(b"\0" * 700_000)
        reg = CollectorRegistry()
        lg = PickLogger(
            d,
            [synth.calibration()],
            registry=reg,
            retry_interval_s=0.2,
            max_queued_frames=64,
            max_frame_wait_s=None,
        )
        worst = 0.0
        for i in range(60):  # ~40 kB per noisy frame: the disk fills after a few picks
            t = time.perf_counter()
            lg.log(synth.pick(i, rng))
            worst = max(worst, time.perf_counter() - t)
            time.sleep(0.005)

        def accounted() -> float:
            return metric(reg, "calwatch_picks_logged_total", camera="cam0") + metric(
                reg, "calwatch_picks_dropped_total", camera="cam0", reason="write_error"
            )

        deadline = time.monotonic() + 10
        while accounted() < 60 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert worst < 0.05
        assert metric(reg, "calwatch_pick_log_write_errors_total") >= 1
        assert metric(reg, "calwatch_pick_log_writable") == 0
        lost = metric(reg, "calwatch_picks_dropped_total", camera="cam0", reason="write_error")
        assert lost >= 1
        assert lg.last_error is not None
        assert "No space left on device" in str(lg.last_error)
        logged_before = metric(reg, "calwatch_picks_logged_total", camera="cam0")
        # space returns: writing resumes in a new file after the retry interval
        filler.unlink()
        deadline = time.monotonic() + 10  # log() refuses picks until the writer writes again
        while metric(reg, "calwatch_pick_log_writable") == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        for i in range(100, 103):
            lg.log(synth.pick(i, rng, with_frame=False))
        t = time.perf_counter()
        lg.close()
        assert time.perf_counter() - t < 10
        assert metric(reg, "calwatch_pick_log_writable") == 1
        assert metric(reg, "calwatch_picks_logged_total", camera="cam0") == logged_before + 3
        assert logged_before + lost == 60
        assert len(repair_leftovers(d)) == 1  # the file abandoned when the disk filled
        files = sorted(d.glob("*.mcap"))
        assert len(files) == 2 and all(verify_file(f).ok for f in files)
        ids = [s.record.pick_id for f in files for s in read_picks(f)]
        assert len(ids) == logged_before + 3
        assert ids[-3:] == ["p000100", "p000101", "p000102"]


def test_torn_file_of_a_full_disk_is_repaired_at_the_next_start(tmp_path: Path) -> None:
    rng = np.random.default_rng(32)
    with tmpfs(tmp_path / "small", "size=512k") as d:
        reg = CollectorRegistry()
        with PickLogger(
            d,
            [synth.calibration()],
            registry=reg,
            retry_interval_s=60,
            max_queued_frames=64,
            max_frame_wait_s=None,
        ) as lg:
            for i in range(40):
                lg.log(synth.pick(i, rng))
        assert metric(reg, "calwatch_pick_log_write_errors_total") >= 1
        logged = metric(reg, "calwatch_picks_logged_total", camera="cam0")
        (active,) = d.glob("*.mcap.active")
        # the next start repairs it on the still-full disk: truncating the torn tail frees
        # more than the summary needs
        reports = repair_leftovers(d)
        assert len(reports) == 1
        (f,) = d.glob("*.mcap")
        assert verify_file(f).ok
        assert len(list(read_picks(f))) == logged
        assert not active.exists()


def test_unwritable_directory_is_a_clear_error_at_start(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "ro", "ro,size=1m") as d:
        reg = CollectorRegistry()
        with pytest.raises(
            PickLogWriteError, match=r"cannot write the pick log at .*/ro: Read-only file system"
        ):
            PickLogger(d, [synth.calibration()], registry=reg)
        assert metric(reg, "calwatch_pick_log_write_errors_total") == 1
        assert metric(reg, "calwatch_pick_log_writable") == 0
    f = tmp_path / "a-file"
    f.write_text("x")
    with pytest.raises(PickLogWriteError, match="a-file"):
        PickLogger(f / "sub", [synth.calibration()], registry=CollectorRegistry())
