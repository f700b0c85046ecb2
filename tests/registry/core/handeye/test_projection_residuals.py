from __future__ import annotations

import cv2
import numpy as np
import pytest

from registry.core.frames import T_from_R_t
from registry.core.handeye.model import Camera, Setup, ViewObservation, robot_side
from registry.core.handeye.projection import pack_corners, project
from registry.core.handeye.residuals import compute_residuals, robust_mean_T
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput
from tests.registry.core.handeye.scenes import make_scene


@pytest.mark.parametrize(
    "dist",
    [
        [],
        [-0.2, 0.08, 0.001, -0.002],
        [-0.2, 0.08, 0.001, -0.002, 0.01],
        [0.3, -0.1, 0.001, 0.002, 0.01, 0.4, -0.05, 0.02],
        [0.3, -0.1, 0.001, 0.002, 0.01, 0.4, -0.05, 0.02, 0.001, -0.002, 0.003, 0.0005],
    ],
)
def test_project_matches_cv2(dist: list[float]) -> None:
    rng = np.random.default_rng(0)
    K = np.array([[1200.0, 0.5, 640.0], [0.0, 1210.0, 480.0], [0.0, 0.0, 1.0]])
    P = rng.uniform([-0.3, -0.2, 0.4], [0.3, 0.2, 1.2], size=(50, 3))
    cam = Camera(K, np.array(dist))
    ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K, np.array(dist) if dist else None)
    np.testing.assert_allclose(project(cam.K, cam.dist, P), ref.reshape(-1, 2), atol=1e-9)


def test_camera_rejects_bad_input() -> None:
    with pytest.raises(InvalidInput, match="coefficients"):
        Camera(np.eye(3), np.zeros(6))
    with pytest.raises(InvalidInput, match="fx, fy > 0"):
        Camera(np.zeros((3, 3)))
    with pytest.raises(InvalidInput, match="both"):
        ViewObservation.make(np.eye(4), uv=np.zeros((4, 2)))
    with pytest.raises(InvalidInput, match="4 corner pixels but 3 board points"):
        ViewObservation.make(np.eye(4), np.zeros((4, 2)), np.zeros((3, 3)))


def test_robust_mean_ignores_one_far_sample() -> None:
    rng = np.random.default_rng(1)
    T0 = T_from_R_t(R_from_rotvec([0.2, 0.1, -0.3]), [0.5, 0.1, 0.2])
    Ts = np.array(
        [
            T0 @ T_from_R_t(R_from_rotvec(rng.normal(0, 1e-3, 3)), rng.normal(0, 1e-4, 3))
            for _ in range(9)
        ]
        + [T0 @ T_from_R_t(R_from_rotvec([0.5, 0, 0]), [0.2, 0, 0])]
    )
    T = robust_mean_T(Ts, 0.5)
    assert np.linalg.norm(T[:3, 3] - T0[:3, 3]) < 1e-4
    assert np.abs(T[:3, :3] - T0[:3, :3]).max() < 2e-3


@pytest.mark.parametrize("setup", list(Setup))
def test_residuals_small_for_true_X_and_large_for_a_wrong_one(setup: Setup) -> None:
    sc = make_scene(np.random.default_rng(2), setup, 12, robot_sigma_mm=0.05, robot_sigma_deg=0.01)
    A = robot_side(setup, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    corners = pack_corners(sc.observations)
    Y, good = compute_residuals(A, B, sc.X, None, sc.camera, corners)
    assert good.consistency_mean_mm < 0.5 and good.consistency_mean_deg < 0.05
    assert good.reprojection_rms_px is not None and good.reprojection_rms_px < 0.6
    assert good.per_view_rms_px is not None and len(good.per_view_rms_px) == 12
    np.testing.assert_allclose(Y[:3, 3], sc.Y[:3, 3], atol=5e-4)
    X_bad = sc.X @ T_from_R_t(R_from_rotvec([0.0, 0.0, np.radians(1.0)]), [0.005, 0, 0])
    _, bad = compute_residuals(A, B, X_bad, None, sc.camera, corners)
    assert bad.consistency_mean_mm > 5 * good.consistency_mean_mm
    assert bad.reprojection_rms_px is not None and bad.reprojection_rms_px > 5.0
