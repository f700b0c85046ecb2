"""Marker pose and its Jacobian through a fisheye CameraModel: exact on exact corners."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.fiducial import estimate_board_pose, estimate_marker_pose, marker_object_points
from registry.core.fiducial_measurement import pose_jacobian
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput

K = np.array([[262.0, 0.0, 321.5], [0.0, 262.5, 238.9], [0.0, 0.0, 1.0]])
D = np.array([0.041, -0.012, 0.0031, -0.0007])
LENS = CameraModel(K, D, (640, 480), DistortionModel.FISHEYE)
AS_RADTAN = CameraModel(K, D, (640, 480))  # the same numbers read as radtan k1, k2, p1, p2
# 35 deg off axis, tilted: where fisheye and radtan readings of k1..k4 differ by tens of px.
T_TRUE = FramedTransform(
    "cam", "fid", T_from_R_t(R_from_rotvec([np.pi + 0.4, 0.3, 0.2]), [0.35, -0.05, 0.5])
)


def test_marker_pose_is_exact_on_exact_fisheye_corners() -> None:
    P = marker_object_points(0.1)
    uv = LENS.project_target(P, T_TRUE)
    pose = estimate_marker_pose(uv, 0.1, LENS, T_TRUE)
    err_m, err_rad = pose.T_cam_fid.distance_to(T_TRUE)
    assert err_m < 1e-9 and err_rad < 1e-9
    assert pose.rms_px < 1e-8
    radtan = estimate_marker_pose(uv, 0.1, AS_RADTAN, T_TRUE)
    assert radtan.T_cam_fid.distance_to(T_TRUE)[0] > 0.01


def test_board_pose_is_exact_on_exact_fisheye_points() -> None:
    g = np.linspace(-0.06, 0.06, 4)
    P = np.array([[x, y, 0.0] for x in g for y in g])
    pose = estimate_board_pose(P, LENS.project_target(P, T_TRUE), LENS)
    err_m, err_rad = pose.T_cam_fid.distance_to(T_TRUE)
    assert err_m < 1e-9 and err_rad < 1e-9


def test_fisheye_pose_jacobian_matches_finite_differences() -> None:
    P = marker_object_points(0.1)
    J = pose_jacobian(T_TRUE, P, LENS)
    h = 1e-7
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        moved = []
        for s in (1.0, -1.0):
            R = R_from_rotvec(s * d[:3]) @ T_TRUE.R
            T = FramedTransform("cam", "fid", T_from_R_t(R, T_TRUE.t + s * d[3:]))
            moved.append(LENS.project_target(P, T).ravel())
        np.testing.assert_allclose(J[:, k], (moved[0] - moved[1]) / (2 * h), rtol=1e-5, atol=1e-3)


def test_fisheye_refinement_converges_from_a_perturbed_start() -> None:
    P = marker_object_points(0.1)
    uv = LENS.project_target(P, T_TRUE)
    r0, _ = cv2.Rodrigues(R_from_rotvec([0.02, -0.01, 0.01]) @ T_TRUE.R)
    t0 = (T_TRUE.t + np.array([0.004, -0.003, 0.01])).reshape(3, 1)
    r, t = LENS.refine_pose(P, uv, r0, t0)
    R, _ = cv2.Rodrigues(r)
    err_m, err_rad = FramedTransform("cam", "fid", T_from_R_t(R, t.ravel())).distance_to(T_TRUE)
    assert err_m < 1e-9 and err_rad < 1e-9


def test_camera_refuses_coefficients_that_do_not_fit_the_model() -> None:
    with pytest.raises(InvalidInput, match="fisheye distortion has 5 coefficients, expected 4"):
        CameraModel(K, np.zeros(5), (640, 480), DistortionModel.FISHEYE)
    with pytest.raises(InvalidInput, match="radtan8 distortion has 5 coefficients, expected 8"):
        CameraModel(K, np.zeros(5), (640, 480), DistortionModel.RADTAN8)
