"""files:<directory>/: the frames a vendor capture tool writes, read as they arrive."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from monitor.check.capture import open_camera
from monitor.check.checks import CheckRunner
from monitor.check.sources import CameraUnavailable
from monitor.check.spool import SpoolDirectorySource
from monitor.check.store import Trigger
from registry.core.drift import Verdict
from tests.monitor.cellkit import camera_config, make_kit

NOW = 1_796_000_000_000_000_000
S = 1_000_000_000


class Wall:
    """A wall clock that sleeping advances (no real waiting)."""

    def __init__(self) -> None:
        self.ns = NOW

    def __call__(self) -> int:
        return self.ns

    def sleep(self, s: float) -> None:
        self.ns += int(s * 1e9)


def frame_file(d: Path, name: str, value: int, mtime_ns: int) -> Path:
    p = d / name
    cv2.imwrite(str(p), np.full((12, 16), value, np.uint8))
    os.utime(p, ns=(mtime_ns, mtime_ns))
    return p


def source(d: Path, wall: Wall) -> SpoolDirectorySource:
    return SpoolDirectorySource(d, wall=wall, sleep=wall.sleep, wait_s=1.0, max_age_s=10.0)


def test_each_grab_is_the_newest_new_frame_stamped_when_written(tmp_path: Path) -> None:
    wall = Wall()
    frame_file(tmp_path, "a.png", 10, NOW - 3 * S)
    frame_file(tmp_path, "b.png", 20, NOW - 2 * S)
    src = source(tmp_path, wall)
    f = src.grab()
    assert (f.image[0, 0], f.stamp_ns, f.source) == (20, NOW - 2 * S, f"files:{tmp_path}/")
    # a.png is older than the frame already used: never delivered; nothing new: unavailable
    with pytest.raises(CameraUnavailable, match=r"no new image within 1 s \(newest b.png"):
        src.grab()
    frame_file(tmp_path, "c.png", 30, wall.ns - S)
    assert src.grab().image[0, 0] == 30


def test_hidden_and_temporary_names_are_never_read(tmp_path: Path) -> None:
    wall = Wall()
    frame_file(tmp_path, ".c.png", 30, NOW - S)
    (tmp_path / "d.png.tmp").write_bytes(b"half a png")
    frame_file(tmp_path, "b.png", 20, NOW - 2 * S)
    assert source(tmp_path, wall).grab().image[0, 0] == 20


def test_a_file_being_written_is_waited_for_and_a_broken_one_skipped(tmp_path: Path) -> None:
    """A file written in place: too recent, it waits; complete, it is read. A file that still
    does not decode once settled (truncated) is skipped with its older neighbour delivered."""
    wall = Wall()
    frame_file(tmp_path, "fresh.png", 50, NOW)  # modified just now: still being written?
    src = source(tmp_path, wall)
    f = src.grab()  # waited until it settled
    assert f.image[0, 0] == 50 and wall.ns >= NOW + int(src.settle_s * 1e9)
    wall.ns += 2 * S
    good = frame_file(tmp_path, "good.png", 60, wall.ns - S)
    torn = tmp_path / "torn.png"  # newer than good.png, settled, but cut short
    torn.write_bytes(good.read_bytes()[:40])
    os.utime(torn, ns=(wall.ns - S // 2, wall.ns - S // 2))
    assert src.grab().image[0, 0] == 60


def test_stale_frames_are_refused_with_their_age(tmp_path: Path) -> None:
    """The capture tool stopped: its last frame is not passed off as the camera's view now."""
    wall = Wall()
    frame_file(tmp_path, "old.png", 10, NOW - 60 * S)
    with pytest.raises(CameraUnavailable, match=r"newest old.png, 6\d.\d s old.*stale"):
        source(tmp_path, wall).grab()
    (tmp_path / "empty").mkdir()
    with pytest.raises(CameraUnavailable, match="is the capture tool writing"):
        source(tmp_path / "empty", wall).grab()
    with pytest.raises(CameraUnavailable, match="cannot list the directory: No such file"):
        source(tmp_path / "missing", wall).grab()


def test_a_check_runs_on_frames_a_capture_tool_writes(tmp_path: Path) -> None:
    """A stand-in for the vendor tool writes the virtual cell's frames at 20 Hz in place (PNG
    bytes in two writes); a fiducial check through files:<dir>/ is ok, on distinct frames."""
    kit = make_kit(tmp_path)
    assert kit.camera.cell is not None
    cell = kit.camera.cell
    spool = tmp_path / "spool"
    spool.mkdir()
    stop = threading.Event()

    def capture_tool() -> None:
        i = 0
        while not stop.is_set():
            png = cv2.imencode(".png", cell.render(time.time_ns()))[1].tobytes()
            with (spool / f"frame-{i % 8}.png").open("wb") as f:  # a ring of 8 names
                f.write(png[: len(png) // 2])
                f.flush()
                time.sleep(0.01)
                f.write(png[len(png) // 2 :])
            i += 1
            time.sleep(0.05)

    writer = threading.Thread(target=capture_tool, daemon=True)
    writer.start()
    try:
        cfg = camera_config(source=f"files:{spool}/")
        with open_camera(cfg.source, kit.clock, serial=cfg.serial, fiducial=cfg.fiducial) as cam:
            assert isinstance(cam.frames, SpoolDirectorySource)
            out = CheckRunner(cfg, cam, kit.registry, kit.clock).run(Trigger.MANUAL)
    finally:
        stop.set()
        writer.join(5)
        kit.registry.close()
    assert out.record.verdict is Verdict.OK, out.record
    assert out.record.frames_used == cfg.frames_per_check
