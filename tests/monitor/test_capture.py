"""Frame sources behind their URIs: OpenCV VideoCapture on a real image sequence, files, sim."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from monitor.check.capture import OpenCvSource, open_camera
from monitor.check.sources import CameraUnavailable, ImageFilesSource
from monitor.sim.cell import VirtualCamera
from registry.errors import InvalidInput


def write_sequence(tmp_path: Path, n: int = 3) -> str:
    rng = np.random.default_rng(1)
    for i in range(n):
        img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / f"frame_{i:03d}.png"), img)
    return str(tmp_path / "frame_%03d.png")


def test_opencv_source_reads_a_sequence_grey(tmp_path: Path) -> None:
    pattern = write_sequence(tmp_path)
    with open_camera(f"opencv:{pattern}", time.time_ns, serial="C", fiducial="x") as cam:
        assert isinstance(cam.frames, OpenCvSource) and cam.robot is None
        frames = [cam.frames.grab() for _ in range(3)]
        assert all(f.image.shape == (48, 64) and f.image.dtype == np.uint8 for f in frames)
        expected = cv2.cvtColor(cv2.imread(str(tmp_path / "frame_001.png")), cv2.COLOR_BGR2GRAY)
        assert np.array_equal(frames[1].image, expected)
        with pytest.raises(CameraUnavailable, match="returned no frame"):
            cam.frames.grab()  # end of the sequence: the camera is gone


def test_opencv_source_unopenable_is_camera_unavailable(tmp_path: Path) -> None:
    src = OpenCvSource(str(tmp_path / "missing_%03d.png"), time.time_ns)
    with pytest.raises(CameraUnavailable, match="cannot open"):
        src.grab()


def test_files_and_sim_sources() -> None:
    with open_camera("files:/nonexistent/*.png", time.time_ns, serial="C", fiducial="x") as cam:
        assert isinstance(cam.frames, ImageFilesSource)
    with open_camera(
        "sim:demo:3", time.time_ns, serial="SIM-X", fiducial="aruco:DICT_5X5_250:7:0.1"
    ) as cam:
        assert isinstance(cam.frames, VirtualCamera) and cam.cell is not None
        assert cam.cell.camera.serial == "SIM-X" and cam.robot is not None
    with pytest.raises(InvalidInput, match="unknown sim scenario 'nope'"):
        open_camera("sim:nope", time.time_ns, serial="C", fiducial="aruco:DICT_5X5_250:7:0.1")


def test_files_source_reads_12_bit_frames_as_their_bits_say(tmp_path: Path) -> None:
    """A Mono12 camera's 16-bit files: the frame is the 8-bit picture, not a near-black one;
    an unreadable file is CameraUnavailable."""
    rng = np.random.default_rng(0)
    grey8 = rng.integers(0, 256, size=(48, 64), dtype=np.uint8)
    grey8[0, 0] = 255
    assert cv2.imwrite(str(tmp_path / "a.png"), grey8.astype(np.uint16) << 4)
    (tmp_path / "b.png").write_bytes(b"not a png")
    src = ImageFilesSource(str(tmp_path / "*.png"), time.time_ns)
    np.testing.assert_array_equal(src.grab().image, grey8)
    with pytest.raises(CameraUnavailable, match="cannot read image"):
        src.grab()
