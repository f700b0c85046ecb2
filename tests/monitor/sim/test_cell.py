"""Virtual cell: fiducial visible and exact, each scheduled fault, sources protocols."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from monitor.check.sources import (
    CameraUnavailable,
    FrameSource,
    ImageFilesSource,
    RobotPoseSource,
    open_frame_source,
)
from monitor.sim.cell import Fault, FaultKind, ManualClock, VirtualCamera, VirtualRobot
from monitor.sim.presets import camera_preset, default_cell
from registry.core.detect import detect_target
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.mount import Setup
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput

T0 = 1_765_584_000_000_000_000  # 2025-12-13 00:00 UTC, ns
HOUR = 3600.0


def fid_error_px(cell, t: int) -> tuple[int, float]:  # type: ignore[no-untyped-def]
    frame = cell.grab()
    det = detect_target(frame.image, cell.fiducial)
    if not det.found:
        return 0, float("nan")
    truth = cell.intrinsics_at(t).project_target(det.object_points, cell.T_cam_fid_at(t))
    return det.n, float(np.abs(det.image_points - truth).max())


@pytest.mark.parametrize("setup", list(Setup))
def test_fiducial_seen_where_truth_says(setup: Setup) -> None:
    clock = ManualClock(T0)
    cell = default_cell(clock, np.random.default_rng(1), setup=setup)
    n, err = fid_error_px(cell, T0)
    assert n == 4 and err < 0.15  # with blur and noise
    assert isinstance(VirtualCamera(cell), FrameSource) and isinstance(
        VirtualRobot(cell), RobotPoseSource
    )
    kp = cell.keypoints_px(cell.objects[0], T0)
    assert kp.shape == (4, 2) and ((kp > 0) & (kp < [640, 480])).all()


def test_nudge_moves_fiducial_from_its_time_on() -> None:
    clock = ManualClock(T0)
    delta = FramedTransform(
        "cam", "camnew", T_from_R_t(R_from_rotvec(np.radians([0.0, 0.5, 0.0])), np.zeros(3))
    )
    cell = default_cell(clock, np.random.default_rng(2))
    cell.faults.append(Fault(FaultKind.NUDGE, T0 + 10_000_000_000, delta=delta))
    before = cell.grab()
    clock.advance(20)
    after = cell.grab()
    d0 = detect_target(before.image, cell.fiducial).image_points
    d1 = detect_target(after.image, cell.fiducial).image_points
    shift = np.linalg.norm(d1 - d0, axis=1).mean()
    assert 3.0 < shift < 6.0  # 0.5 deg at f = 522 px: 4.6 px
    assert not np.allclose(cell.X_at(after.stamp_ns).matrix, cell.X_at(before.stamp_ns).matrix)


def test_thermal_drift_scales_focal() -> None:
    clock = ManualClock(T0)
    cell = default_cell(clock, np.random.default_rng(3))
    cell.faults.append(Fault(FaultKind.THERMAL_DRIFT, T0, ppm_per_hour=50.0))
    clock.advance(10 * HOUR)
    fx0 = cell.camera.intrinsics.fx
    assert cell.intrinsics_at(clock()).fx == pytest.approx(fx0 * (1 + 500e-6))


def test_occlusion_disconnect_corruption_and_stale_pose() -> None:
    clock = ManualClock(T0)
    cell = default_cell(clock, np.random.default_rng(4))
    cell.faults += [
        Fault(FaultKind.OCCLUDED_FIDUCIAL, T0 + 1_000_000_000, T0 + 2_000_000_000),
        Fault(FaultKind.DISCONNECT, T0 + 2_000_000_000, T0 + 3_000_000_000),
        Fault(FaultKind.CORRUPT_FRAME, T0 + 3_000_000_000, T0 + 4_000_000_000),
        Fault(FaultKind.STALE_POSE, T0 + 4_000_000_000, T0 + 5_000_000_000),
    ]
    good = cell.grab().image
    clock.advance(1.5)
    assert not detect_target(cell.grab().image, cell.fiducial).found
    clock.advance(1.0)
    with pytest.raises(CameraUnavailable, match="disconnected"):
        VirtualCamera(cell).grab()
    clock.advance(1.0)
    torn = cell.grab().image
    assert (torn == 0).mean() > 0.2 and (good == 0).mean() < 0.01
    clock.advance(1.0)  # stale from T0 + 4 s: the reported pose no longer follows the robot
    first = VirtualRobot(cell).current_pose()
    cell.move_robot(
        FramedTransform("base", "flange", T_from_R_t(np.eye(3), np.array([0.1, 0.2, 0.3])))
    )
    clock.advance(0.2)
    held = VirtualRobot(cell).current_pose()
    assert held.stamp_ns == first.stamp_ns == T0 + 4_000_000_000
    assert np.array_equal(held.T_base_flange.matrix, first.T_base_flange.matrix)
    clock.advance(1.0)
    live = VirtualRobot(cell).current_pose()
    assert live.stamp_ns == clock() and np.allclose(live.T_base_flange.t, [0.1, 0.2, 0.3])
    assert detect_target(cell.grab().image, cell.fiducial).found


def test_fault_validation() -> None:
    with pytest.raises(InvalidInput, match="T_cam_camnew"):
        Fault(FaultKind.NUDGE, T0)
    with pytest.raises(InvalidInput, match="ends before"):
        Fault(FaultKind.DISCONNECT, T0, T0)
    with pytest.raises(InvalidInput, match="unknown camera preset"):
        camera_preset("gopro")


def test_image_files_source(tmp_path: Path) -> None:
    for i in range(2):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((20, 30, 3), 40 * (i + 1), np.uint8))
    clock = ManualClock(T0)
    src = open_frame_source(f"files:{tmp_path}/*.png", clock)
    assert isinstance(src, ImageFilesSource) and isinstance(src, FrameSource)
    a, b, c = src.grab(), src.grab(), src.grab()
    assert a.image.shape == (20, 30) and a.image[0, 0] == 40 and b.image[0, 0] == 80
    assert c.image[0, 0] == 40 and a.stamp_ns == T0
    with pytest.raises(CameraUnavailable, match="no image files"):
        open_frame_source(f"files:{tmp_path}/*.jpg", clock).grab()
    (tmp_path / "bad.bmp").write_text("not an image")
    with pytest.raises(CameraUnavailable, match="cannot read"):
        open_frame_source(f"files:{tmp_path}/*.bmp", clock).grab()
    with pytest.raises(InvalidInput, match="unknown frame source"):
        open_frame_source("usb:0", clock)
