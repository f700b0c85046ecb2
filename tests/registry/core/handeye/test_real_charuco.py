"""ROS-Industrial eye-to-hand ChArUco set (ABB arm, 16 views): the published acceptance.

Detection happens here with plain OpenCV 5 (``CharucoDetector``, ``matchImagePoints``,
``solvePnP``). Acceptance (industrial_calibration, examples/extrinsic_hand_eye.cpp): per-point
reprojection RMS / 2 < 1.5 px, mean |camera->target (calibration) - PnP| < 6 mm and < 1.5 deg,
with views 2 and 15 (6-9 corners) rejected.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from registry.calibrate.hand_eye import inputs_from_ros_industrial, run_hand_eye
from registry.core.camera import CameraModel
from registry.core.corner_space import CornerSpace
from registry.core.detect import detect_target
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.handeye import Code, HandEyeResult, Setup, solve_hand_eye
from registry.core.handeye.observe import observation_from_corners
from registry.core.rotations import R_from_q_xyzw
from registry.core.targets import parse_target_spec
from registry.io.ros_industrial import read_ros_industrial_dataset
from tests.registry.core.handeye.rosi_data import RosiSet, load

DATASET = "industrial_calibration_test_set_charuco"


@pytest.fixture(scope="module")
def rosi(shared_data: Path) -> RosiSet:
    root = shared_data / DATASET
    if not (root / "cal_data.yaml").is_file():
        pytest.skip(f"{root} not found")
    return load(root)


@pytest.fixture(scope="module")
def result(rosi: RosiSet) -> HandEyeResult:
    return solve_hand_eye(
        Setup.EYE_TO_HAND, rosi.T_base_tool0, rosi.observations, camera=rosi.camera
    )


def test_board_layout_and_detection(rosi: RosiSet, shared_data: Path) -> None:
    # 7 rows is odd: the legacy-pattern flag (which changed even-row boards in OpenCV 4.6)
    # must not change anything, and the PnP fit per view must be good.
    legacy = load(shared_data / DATASET, legacy=True)
    assert legacy.n_corners == rosi.n_corners
    assert len(rosi.n_corners) == 16
    assert rosi.n_corners[2] < 10 and rosi.n_corners[15] < 10
    assert all(n >= 10 for i, n in enumerate(rosi.n_corners) if i not in (2, 15))
    assert max(r for r in rosi.pnp_rms_px if np.isfinite(r)) < 1.5


def test_weak_views_rejected_automatically(result: HandEyeResult) -> None:
    assert [r.index for r in result.rejected_samples] == [2, 15]
    assert [d.code for d in result.diagnostics].count(Code.WEAK_VIEW) == 2
    assert result.ok, [d.to_dict() for d in result.errors]


def test_published_acceptance(result: HandEyeResult) -> None:
    res = result.residuals
    assert result.selected.method == "refined"
    assert res.reprojection_rms_px is not None
    assert res.reprojection_rms_px / 2.0 < 1.5
    assert res.cam_target_vs_pnp_mean_mm < 6.0
    assert res.cam_target_vs_pnp_mean_deg < 1.5


def test_every_method_solves_and_agrees_with_the_published_guess(result: HandEyeResult) -> None:
    # OpenCV 4.6 got TSAI ~700 mm wrong here (opencv#24871); 5.x must not. The published initial
    # guess of T_base_camera is not ground truth, only a coarse cross-check.
    guess = FramedTransform(
        "base",
        "cam",
        T_from_R_t(
            R_from_q_xyzw([-0.048080, -0.558686, 0.827604, -0.025104]),
            [-0.019646, 1.27843, 0.283965],
        ),
    )
    for m in result.methods:
        assert m.transform is not None, m.failure
        d_m, d_rad = m.transform.distance_to(guess)
        assert d_m < 0.06 and np.degrees(d_rad) < 3.0, (m.method, d_m, np.degrees(d_rad))
    d_m, d_rad = result.transform.distance_to(guess)
    assert d_m < 0.02 and np.degrees(d_rad) < 2.0


def test_end_to_end_with_the_project_reader_and_detector(shared_data: Path) -> None:
    # The same acceptance through calwatch's own pieces: the ROS-I dataset reader, the target
    # spec and detector of registry.core.detect, PnP from observation_from_corners.
    ds = read_ros_industrial_dataset(shared_data / DATASET)
    spec = parse_target_spec(ds.target_spec)
    camera = CameraModel(ds.K, ds.distortion, (1600, 1200))
    observations = []
    for path in ds.images:
        det = detect_target(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), spec)
        observations.append(observation_from_corners(det.image_points, det.object_points, camera))
    assert ds.eye_to_hand
    res = solve_hand_eye(Setup.EYE_TO_HAND, list(ds.poses), observations, camera=camera)
    assert res.ok and [r.index for r in res.rejected_samples] == [2, 15]
    assert res.residuals.reprojection_rms_px is not None
    assert res.residuals.reprojection_rms_px / 2.0 < 1.5
    assert res.residuals.cam_target_vs_pnp_mean_mm < 6.0
    assert res.residuals.cam_target_vs_pnp_mean_deg < 1.5


@pytest.mark.parametrize("space", list(CornerSpace))
def test_calibrate_path_passes_the_acceptance_in_each_corner_space(
    shared_data: Path, space: CornerSpace
) -> None:
    # `calibrate hand-eye --dataset` end to end (reader, batch detection, solve) with corners
    # refined in the image and in patches undistorted with the dataset's intrinsics.
    run = run_hand_eye(inputs_from_ros_industrial(shared_data / DATASET), corner_space=space)
    res = run.result
    assert res.ok and [r.index for r in res.rejected_samples] == [2, 15]
    assert res.selected.method == "refined"
    assert res.residuals.reprojection_rms_px is not None
    assert res.residuals.reprojection_rms_px / 2.0 < 1.5
    assert res.residuals.cam_target_vs_pnp_mean_mm < 6.0
    assert res.residuals.cam_target_vs_pnp_mean_deg < 1.5
