"""The pure check pipeline on synthetic frames: every verdict and every fault it must survive."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.drift import CalibrationVersions, DriftThresholds, FailureReason, Verdict
from registry.core.fiducial_check import (
    base_from_camera,
    check_fiducial,
    measure_in_base,
)
from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput
from tests.synthetic_marker import add_noise, nudge_camera, render_marker, small_scene

SET = CalibrationVersions("intrinsics/1", "hand-eye/1")
TH = DriftThresholds(warn_mm=0.3, alarm_mm=1.0, warn_deg=0.2, alarm_deg=0.5)
BASE_CAM = FramedTransform("base", "cam", T_from_R_t(R_from_rotvec([2.0, 0.1, 0.0]), [0.4, 0, 1]))


@pytest.fixture(scope="module")
def cell() -> dict:
    fid, size, K, T = small_scene()
    intr = CameraModel(K, np.zeros(5), size, DistortionModel.RADTAN5)
    rng = np.random.default_rng(11)
    clean = render_marker(fid, K, T, size)
    ref = measure_in_base([add_noise(clean, rng) for _ in range(10)], fid, intr, BASE_CAM)
    nudged = render_marker(fid, K, nudge_camera(T, T_from_R_t(np.eye(3), [1.5e-3, 0, 0])), size)
    return {"fid": fid, "intr": intr, "clean": clean, "nudged": nudged, "ref": ref, "rng": rng}


def run(cell: dict, frames: list, **kw: object) -> tuple:
    args: dict = {
        "fiducial": cell["fid"],
        "intrinsics": cell["intr"],
        "hand_eye": BASE_CAM,
        "reference": cell["ref"],
        "reference_set": SET,
        "active_set": SET,
        "thresholds": TH,
    }
    args.update(kw)
    return check_fiducial(frames, **args)


def frames(cell: dict, key: str = "clean", n: int = 5) -> list:
    return [add_noise(cell[key], cell["rng"]) for _ in range(n)]


def test_static_cell_is_ok_and_measured_in_base(cell: dict) -> None:
    out, m = run(cell, frames(cell))
    assert out.verdict is Verdict.OK, out.detail
    assert isinstance(m, FiducialMeasurement) and m.T.name == "T_base_fid"
    assert out.drift is not None and out.drift.translation_mm < 0.1


def test_nudged_camera_alarms(cell: dict) -> None:
    out, _ = run(cell, frames(cell, "nudged"))
    assert out.verdict is Verdict.ALARM, out.detail
    assert out.drift is not None and 1.3 < out.drift.translation_mm < 1.7


def test_new_hand_eye_after_commissioning_is_uncommissioned_not_an_alarm(cell: dict) -> None:
    new_set = CalibrationVersions("intrinsics/1", "hand-eye/2")
    out, m = run(cell, frames(cell, "nudged"), active_set=new_set)
    assert (out.verdict, m) == (Verdict.UNCOMMISSIONED, None)
    assert "hand-eye/1 -> hand-eye/2" in out.detail
    out, _ = run(cell, frames(cell), reference=None, reference_set=None)
    assert out.verdict is Verdict.UNCOMMISSIONED


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda fs: [np.full_like(f, 128) for f in fs], FailureReason.FIDUCIAL_NOT_FOUND),
        (lambda fs: [f[:240, :320].copy() for f in fs], FailureReason.FRAME_SIZE_MISMATCH),
        (lambda fs: [f.astype(np.float32) for f in fs], FailureReason.CORRUPTED_FRAME),
        (lambda fs: [f[..., None].repeat(3, 2) for f in fs], FailureReason.CORRUPTED_FRAME),
    ],
)
def test_faults_become_failed_verdicts(cell: dict, mutate: object, reason: FailureReason) -> None:
    out, m = run(cell, mutate(frames(cell)))  # type: ignore[operator]
    assert (out.verdict, out.reason, m) == (Verdict.FAILED, reason, None)
    assert out.detail


def test_occluded_in_a_minority_of_frames_still_measures(cell: dict) -> None:
    fs = frames(cell)
    fs[1] = np.full_like(fs[1], 128)
    fs[3] = np.full_like(fs[3], 128)
    out, m = run(cell, fs)
    assert out.verdict is Verdict.OK and m is not None and m.n_frames == 3
    fs[0] = np.full_like(fs[0], 128)
    out, _ = run(cell, fs)
    assert out.reason is FailureReason.FIDUCIAL_NOT_FOUND


def test_missing_calibrations_and_robot_pose(cell: dict) -> None:
    out, _ = run(cell, frames(cell), hand_eye=None)
    assert out.reason is FailureReason.NO_HAND_EYE
    out, _ = run(cell, frames(cell), intrinsics=None)
    assert out.reason is FailureReason.NO_INTRINSICS
    flange_cam = FramedTransform("flange", "cam", np.eye(4))
    out, _ = run(cell, frames(cell), hand_eye=flange_cam)
    assert out.reason is FailureReason.NO_ROBOT_POSE


def test_eye_in_hand_goes_through_the_check_pose(cell: dict) -> None:
    flange_cam = FramedTransform(
        "flange", "cam", T_from_R_t(R_from_rotvec([0, 0, 0.3]), [0, 0, 0.1])
    )
    base_flange = BASE_CAM @ flange_cam.inverse()
    T = base_from_camera(flange_cam, base_flange)
    np.testing.assert_allclose(T.matrix, BASE_CAM.matrix, atol=1e-12)
    out, _ = run(cell, frames(cell), hand_eye=flange_cam, T_base_flange=base_flange)
    assert out.verdict is Verdict.OK, out.detail
    with pytest.raises(InvalidInput, match="T_base_cam or T_flange_cam"):
        base_from_camera(FramedTransform("tcp", "cam", np.eye(4)), None)
