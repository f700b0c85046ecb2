"""N-frame combination and its predicted uncertainty, against ground truth on synthetic frames."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from registry.core.camera import CameraModel
from registry.core.fiducial import FramePose, estimate_marker_pose, marker_object_points
from registry.core.fiducial_measurement import (
    FiducialUnstable,
    combine_frame_poses,
    geometric_median,
    measure_fiducial,
    to_base_frame,
    to_base_frame_eye_in_hand,
)
from registry.core.frames import FramedTransform, T_from_R_t, inv_T
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput
from tests.synthetic_marker import add_noise, nudge_camera, render_marker, small_scene

DIST0 = np.zeros(5)


def cam(K: np.ndarray) -> CameraModel:
    """The ideal camera of ``K`` (the pose functions do not use the image size)."""
    return CameraModel(K, DIST0, (640, 480))


N_FRAMES = 5
SEEDS = 64
T_BASE_CAM = T_from_R_t(R_from_rotvec([0.3, -1.9, 0.4]), [0.8, 0.3, 1.4])
NUDGE = T_from_R_t(R_from_rotvec(np.radians([0.03, -0.02, 0.01])), [3e-4, -2e-4, 5e-4])


def _drift_runs(nudge: np.ndarray, seeds: int) -> dict[str, np.ndarray]:
    """Reference then check over seeds: drift error against the true drift, predicted cov."""
    fid, size, K, T = small_scene()
    T1 = nudge_camera(T, nudge)
    clean0, clean1 = render_marker(fid, K, T, size), render_marker(fid, K, T1, size)
    base_cam = FramedTransform("base", "cam", T_BASE_CAM)
    ref_true, meas_true = T_BASE_CAM @ T, T_BASE_CAM @ T1
    true = np.r_[
        Rotation.from_matrix(meas_true[:3, :3] @ ref_true[:3, :3].T).as_rotvec(),
        meas_true[:3, 3] - ref_true[:3, 3],
    ]
    est, covs, sigmas = [], [], []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        ref = measure_fiducial(
            [add_noise(clean0, rng) for _ in range(N_FRAMES)], fid, CameraModel(K, DIST0, size)
        )
        chk = measure_fiducial(
            [add_noise(clean1, rng) for _ in range(N_FRAMES)], fid, CameraModel(K, DIST0, size)
        )
        rb, cb = to_base_frame(ref, base_cam), to_base_frame(chk, base_cam)
        est.append(np.r_[Rotation.from_matrix(cb.T.R @ rb.T.R.T).as_rotvec(), cb.T.t - rb.T.t])
        covs.append(rb.cov + cb.cov)
        sigmas.append(chk.corner_sigma_px)
    return {
        "err": np.array(est) - true,
        "true": true,
        "cov": np.array(covs),
        "sigma": np.array(sigmas),
    }


@pytest.fixture(scope="module")
def runs() -> dict[str, np.ndarray]:
    """A static scene: the true drift is exactly zero, so every error is measurement noise."""
    return _drift_runs(np.eye(4), SEEDS)


@pytest.mark.parametrize(
    ("block", "name"), [(slice(3, 6), "translation"), (slice(0, 3), "rotation")]
)
def test_drift_error_is_covered_by_predicted_uncertainty(
    runs: dict[str, np.ndarray], block: slice, name: str
) -> None:
    d2 = np.array(
        [
            e[block] @ np.linalg.solve(C[block, block], e[block])
            for e, C in zip(runs["err"], runs["cov"], strict=True)
        ]
    )
    coverage = float(np.mean(d2 <= chi2.ppf(0.95, 3)))  # the 3-D "2 sigma" region
    assert coverage >= 0.85, f"{name}: {coverage:.0%} of runs inside the predicted 95 % region"
    # Over-predicting would pass the line above: the mean Mahalanobis square must be ~3 too.
    assert 1.8 <= float(np.mean(d2)) <= 4.5, f"{name}: mean chi2 {np.mean(d2):.2f}, expected ~3"


def test_predicted_noise_floor_matches_empirical_spread(runs: dict[str, np.ndarray]) -> None:
    err, cov = runs["err"], runs["cov"]
    for block in (slice(3, 6), slice(0, 3)):
        C_emp = np.cov(err[:, block].T)
        C_pred = cov[:, block, block].mean(axis=0)
        w, V = np.linalg.eigh(C_pred)
        for k in (0, 2):  # best and worst axis of the prediction
            v = V[:, k]
            ratio = np.sqrt(v @ C_emp @ v) / np.sqrt(w[k])
            assert 0.7 <= ratio <= 1.3, f"empirical/predicted sigma {ratio:.2f} on axis {k}"


def test_nudge_is_measured_against_ground_truth() -> None:
    r = _drift_runs(NUDGE, 12)
    mean_err = r["err"].mean(axis=0)
    # Translation: the true drift (0.66 mm here) is recovered to ~0.1 mm: beyond the noise of
    # the mean (~0.02 mm) the SUBPIX corners move their bias with the sub-pixel phase of the
    # image (pixel locking), ~0.01 px, which shows most in depth.
    assert np.linalg.norm(r["true"][3:]) > 5e-4
    assert np.linalg.norm(mean_err[3:]) < 2e-4
    # Rotation: SUBPIX corners lock to the pixel grid (a sub-pixel shift moves their bias by
    # ~0.02 px), which a small marker's tilt magnifies: ~0.05 deg here, beside 0.04 deg of drift.
    assert np.degrees(np.linalg.norm(mean_err[:3])) < 0.08


def test_corner_sigma_is_estimated_consistently(runs: dict[str, np.ndarray]) -> None:
    s = runs["sigma"]
    # Measured directly on these renders (scatter of detected corners): ~0.032 px per coordinate.
    assert 0.022 < float(np.median(s)) < 0.045
    assert float(np.std(s) / np.mean(s)) < 0.3  # 34 degrees of freedom: ~12 % relative spread


def _frame(T: np.ndarray, rng: np.random.Generator, K: np.ndarray) -> FramePose:
    P = marker_object_points(0.1)
    pc = (T[:3, :3] @ P.T + T[:3, 3:4]).T @ K.T
    uv = pc[:, :2] / pc[:, 2:3] + rng.normal(0.0, 0.05, (4, 2))
    return estimate_marker_pose(uv, 0.1, cam(K), FramedTransform("cam", "fid", T))


def test_outlier_frame_is_rejected_and_majority_required() -> None:
    _, _, K, T = small_scene()
    rng = np.random.default_rng(7)
    good = [_frame(T, rng, K) for _ in range(4)]
    moved = _frame(T_from_R_t(T[:3, :3], T[:3, 3] + [0.01, 0.0, 0.0]), rng, K)
    m = combine_frame_poses([*good[:2], moved, *good[2:]], cam(K))
    assert m.inliers == (True, True, False, True, True)
    assert m.n_frames == 4
    assert np.linalg.norm(m.T.t - T[:3, 3]) < 3e-4
    scattered = [
        _frame(T_from_R_t(T[:3, :3], T[:3, 3] + off), rng, K)
        for off in ([0.0, 0.02, 0.0], [0.0, 0.0, 0.03])
    ]
    with pytest.raises(FiducialUnstable, match=r"only \d of 5 frames agree"):
        combine_frame_poses([good[0], good[1], moved, *scattered], cam(K))


def test_combination_needs_frames() -> None:
    _, _, K, _ = small_scene()
    with pytest.raises(InvalidInput, match="no frames to combine"):
        combine_frame_poses([], cam(K))


def test_geometric_median_resists_an_outlier() -> None:
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [100.0, 100, 100]])
    gm = geometric_median(X)
    assert np.linalg.norm(gm) < 0.6
    assert np.mean(X, axis=0)[0] > 20  # the mean is dragged away; the median is not


def test_base_frame_mapping_rotates_covariance_and_composes_eye_in_hand() -> None:
    _, _, K, T = small_scene()
    rng = np.random.default_rng(8)
    m = combine_frame_poses([_frame(T, rng, K) for _ in range(5)], cam(K))
    base_cam = FramedTransform("base", "cam", T_BASE_CAM)
    b = to_base_frame(m, base_cam)
    assert (b.T.parent, b.T.child) == ("base", "fid")
    np.testing.assert_allclose(b.T.matrix, T_BASE_CAM @ m.T.matrix, atol=1e-12)
    R = T_BASE_CAM[:3, :3]
    np.testing.assert_allclose(b.cov[3:, 3:], R @ m.cov[3:, 3:] @ R.T, rtol=1e-9, atol=1e-20)
    # Eigenvalues (noise floor) do not depend on the frame they are expressed in.
    np.testing.assert_allclose(b.translation_sigma_m, m.translation_sigma_m, rtol=1e-9)
    flange_cam = FramedTransform(
        "flange", "cam", T_from_R_t(R_from_rotvec([0, 0, 0.5]), [0, 0.05, 0.1])
    )
    base_flange = FramedTransform("base", "flange", T_BASE_CAM @ inv_T(flange_cam.matrix))
    e = to_base_frame_eye_in_hand(m, base_flange, flange_cam)
    np.testing.assert_allclose(e.T.matrix, b.T.matrix, atol=1e-9)


@pytest.mark.parametrize("board", [False, True])
def test_covariance_matches_exact_gaussian_corner_noise(board: bool) -> None:
    # Points with exactly known iid Gaussian noise (no detector): the propagated covariance must
    # match the empirical spread of the N-frame mean, for a marker and for a board.
    from registry.core.fiducial import estimate_board_pose

    _, _, K, T = small_scene()
    if board:
        gx, gy = np.meshgrid(np.arange(5) * 0.02 - 0.04, np.arange(4) * 0.02 - 0.03)
        P = np.c_[gx.ravel(), gy.ravel(), np.zeros(gx.size)]
    else:
        P = marker_object_points(0.1)
    pc = (T[:3, :3] @ P.T + T[:3, 3:4]).T @ K.T
    uv0 = pc[:, :2] / pc[:, 2:3]
    prior = FramedTransform("cam", "fid", T)
    rng = np.random.default_rng(21)
    ts, covs = [], []
    for _ in range(150):
        frames = []
        for _ in range(N_FRAMES):
            uv = uv0 + rng.normal(0.0, 0.1, uv0.shape)
            if board:
                frames.append(estimate_board_pose(P, uv, cam(K), prior))
            else:
                frames.append(estimate_marker_pose(uv, 0.1, cam(K), prior))
        m = combine_frame_poses(frames, cam(K), anisotropic=False)
        ts.append(m.T.t)
        covs.append(m.cov[3:, 3:])
    C_emp, C_pred = np.cov(np.array(ts).T), np.mean(covs, axis=0)
    w, V = np.linalg.eigh(C_pred)
    for k in range(3):
        ratio = np.sqrt(V[:, k] @ C_emp @ V[:, k] / w[k])
        assert 0.8 < ratio < 1.2, f"axis {k}: empirical/predicted {ratio:.3f}"
