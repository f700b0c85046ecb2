"""The stages of :func:`combine_frame_poses`, each on its own: frame information, outlier
rejection, the mean pose, the corner noise and the pose covariance (and that together they are
the combination)."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.fiducial_measurement import (
    FiducialUnstable,
    combine_frame_poses,
    corner_noise,
    frame_information,
    mean_pose,
    pose_covariance,
    reject_outlier_frames,
)
from registry.core.frames import T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.errors import CalibrationError, InvalidInput
from tests.registry.core.test_fiducial_measurement import _frame, cam
from tests.synthetic_marker import small_scene


@pytest.fixture
def scene() -> tuple[np.ndarray, np.ndarray]:
    _, _, K, T = small_scene()
    return K, T


def test_frame_information_is_each_frames_jtj_and_refuses_an_unobservable_pose(
    scene: tuple[np.ndarray, np.ndarray],
) -> None:
    K, T = scene
    f = _frame(T, np.random.default_rng(1), K)
    (info,) = frame_information([f], cam(K))
    assert info.shape == (6, 6) and np.allclose(info, info.T)
    assert np.all(np.linalg.eigvalsh(info) > 0)
    flat = type(f)(f.T_cam_fid, f.P_fid * [1.0, 0.0, 0.0], f.uv, f.residuals_px, f.ambiguity)
    with pytest.raises(CalibrationError, match="not observable"):
        frame_information([flat], cam(K))


def test_outlier_rejection_keeps_the_majority_and_refuses_a_moving_fiducial(
    scene: tuple[np.ndarray, np.ndarray],
) -> None:
    K, T = scene
    rng = np.random.default_rng(7)
    good = [_frame(T, rng, K) for _ in range(4)]
    moved = _frame(T_from_R_t(T[:3, :3], T[:3, 3] + [0.01, 0.0, 0.0]), rng, K)
    frames = [*good[:2], moved, *good[2:]]
    assert reject_outlier_frames(frames, frame_information(frames, cam(K))) == (
        True,
        True,
        False,
        True,
        True,
    )
    assert reject_outlier_frames(good[:2], []) == (True, True)  # < 3 frames: no centre to test
    scattered = [
        good[0],
        good[1],
        moved,
        *(
            _frame(T_from_R_t(T[:3, :3], T[:3, 3] + off), rng, K)
            for off in ([0.0, 0.02, 0.0], [0.0, 0.0, 0.03])
        ),
    ]
    with pytest.raises(FiducialUnstable, match=r"only \d of 5 frames agree"):
        reject_outlier_frames(scattered, frame_information(scattered, cam(K)))


def test_mean_pose_averages_translation_and_rotation(
    scene: tuple[np.ndarray, np.ndarray],
) -> None:
    K, T = scene
    rng = np.random.default_rng(3)
    a, b = _frame(T, rng, K), _frame(T, rng, K)
    twist = T_from_R_t(R_from_rotvec([0.0, 0.0, 0.01]), [0.002, 0.0, 0.0])
    b = type(b)(a.T_cam_fid.__class__("cam", "fid", a.T_cam_fid.matrix @ twist), b.P_fid, b.uv,
                b.residuals_px, b.ambiguity)  # fmt: skip
    m = mean_pose([a, b])
    np.testing.assert_allclose(m.t, (a.T_cam_fid.t + b.T_cam_fid.t) / 2, atol=1e-15)
    half = a.T_cam_fid.R @ R_from_rotvec([0.0, 0.0, 0.005])
    np.testing.assert_allclose(m.R, half, atol=1e-9)
    assert (m.parent, m.child) == ("cam", "fid")


def test_corner_noise_from_scatter_with_its_degrees_of_freedom(
    scene: tuple[np.ndarray, np.ndarray],
) -> None:
    K, T = scene
    rng = np.random.default_rng(11)
    frames = [_frame(T, rng, K) for _ in range(40)]  # corners with 0.05 px noise per axis
    iso = corner_noise(frames, anisotropic=False)
    assert iso.axes is None and iso.dof == 2 * 4 * 39
    assert iso.var_rt[0] == iso.var_rt[1]
    assert 0.04 < np.sqrt(iso.var_rt[0]) < 0.06
    aniso = corner_noise(frames, anisotropic=True)
    assert aniso.axes is not None and len(aniso.axes) == 40
    assert np.mean(aniso.var_rt) == pytest.approx(iso.var_rt[0], rel=1e-9)  # a rotation of axes
    one = corner_noise(frames[:1], anisotropic=False)
    assert one.dof == 2 * (4 - 3)  # one frame: its PnP residuals, M - 3 per axis
    with pytest.raises(InvalidInput, match="leave no residual"):
        f = frames[0]
        three = type(f)(f.T_cam_fid, f.P_fid[:3], f.uv[:3], f.residuals_px[:3], 1.0)
        corner_noise([three], anisotropic=False)


def test_pose_covariance_shrinks_with_frames_and_scales_with_noise(
    scene: tuple[np.ndarray, np.ndarray],
) -> None:
    K, T = scene
    rng = np.random.default_rng(5)
    frames = [_frame(T, rng, K) for _ in range(8)]
    noise = corner_noise(frames, anisotropic=False)
    c8 = pose_covariance(frames, cam(K), noise)
    c2 = pose_covariance(frames[:2], cam(K), noise)
    assert np.allclose(c8, c8.T) and np.all(np.linalg.eigvalsh(c8) > 0)
    assert np.trace(c2) / np.trace(c8) == pytest.approx(4.0, rel=0.05)  # 1/N for equal frames
    louder = type(noise)(noise.var_rt * 4.0, noise.dof)
    np.testing.assert_allclose(pose_covariance(frames, cam(K), louder), 4.0 * c8, rtol=1e-12)


def test_the_stages_together_are_the_combination(scene: tuple[np.ndarray, np.ndarray]) -> None:
    K, T = scene
    rng = np.random.default_rng(7)
    frames = [_frame(T, rng, K) for _ in range(5)]
    m = combine_frame_poses(frames, cam(K), anisotropic=True)
    inliers = reject_outlier_frames(frames, frame_information(frames, cam(K)))
    used = [f for f, ok in zip(frames, inliers, strict=True) if ok]
    noise = corner_noise(used, anisotropic=True)
    assert m.inliers == inliers
    np.testing.assert_array_equal(m.T.matrix, mean_pose(used).matrix)
    np.testing.assert_array_equal(m.cov, pose_covariance(used, cam(K), noise))
    assert m.dof == noise.dof
