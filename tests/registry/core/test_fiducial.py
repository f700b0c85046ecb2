"""Detection and single-frame pose of the fiducial on synthetic frames with known ground truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from registry.core.camera import CameraModel
from registry.core.fiducial import (
    CorruptFrame,
    DuplicateFiducial,
    FiducialNotFound,
    FrameSizeMismatch,
    MarkerFiducial,
    check_grey_frame,
    detect_marker,
    estimate_board_pose,
    estimate_marker_pose,
    marker_object_points,
)
from registry.core.frames import FramedTransform, T_from_R_t, rotation_angle
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput
from tests.synthetic_marker import add_noise, make_K, render_marker, small_scene, true_corners

DIST0 = np.zeros(5)


def cam(K: np.ndarray) -> CameraModel:
    """The ideal camera of ``K`` (the pose functions do not use the image size)."""
    return CameraModel(K, DIST0, (640, 480))


@pytest.fixture(scope="module")
def scene() -> tuple:
    fid, size, K, T = small_scene()
    return fid, size, K, T, render_marker(fid, K, T, size)


def test_detects_marker_corners_near_projection(scene: tuple) -> None:
    fid, _, K, T, clean = scene
    uv = detect_marker(add_noise(clean, np.random.default_rng(0)), fid)
    # SUBPIX corners of a blurred square sit ~0.15 px inside the true corner (PITFALLS: SUBPIX
    # depth bias); the order must be OpenCV's (top-left, top-right, bottom-right, bottom-left).
    err = np.linalg.norm(uv - true_corners(fid, K, T), axis=1)
    assert err.max() < 0.35


def test_pose_matches_ground_truth_laterally_and_depth_bias_is_small(scene: tuple) -> None:
    fid, _, K, T, clean = scene
    rng = np.random.default_rng(1)
    ts = []
    for _ in range(10):
        p = estimate_marker_pose(detect_marker(add_noise(clean, rng), fid), fid.side_m, cam(K))
        assert (p.T_cam_fid.parent, p.T_cam_fid.child) == ("cam", "fid")
        assert rotation_angle(p.T_cam_fid.R.T @ T[:3, :3]) < np.radians(0.5)
        assert p.rms_px < 0.2
        ts.append(p.T_cam_fid.t)
    err = np.mean(ts, axis=0) - T[:3, 3]
    assert np.all(np.abs(err[:2]) < 2e-4)  # lateral: 0.2 mm
    assert abs(err[2]) < 0.005 * T[2, 3]  # depth: the documented SUBPIX bias, < 0.5 %


def test_prior_resolves_the_ippe_flip_of_a_small_marker() -> None:
    # A 50 mm marker at 2 m (15 px) tilted 15 deg: the two IPPE minima fit almost equally well
    # and noise alone picks the flipped one (~30 deg off) in a sizeable share of frames.
    K = make_K(600.0, (640, 480))
    R = R_from_rotvec([np.radians(15.0), 0.0, 0.0]) @ R_from_rotvec([np.pi, 0.0, 0.0])
    T = T_from_R_t(R, [0.05, 0.0, 2.0])
    P = marker_object_points(0.05)
    pc = (R @ P.T + T[:3, 3:4]).T @ K.T
    uv0 = pc[:, :2] / pc[:, 2:3]
    prior = FramedTransform("cam", "fid", T)
    rng = np.random.default_rng(0)
    flipped_bare, worst_with_prior = 0, 0.0
    for _ in range(50):
        uv = uv0 + rng.normal(0.0, 0.1, uv0.shape)
        bare = estimate_marker_pose(uv, 0.05, cam(K))
        flipped_bare += rotation_angle(bare.T_cam_fid.R.T @ R) > np.radians(18.0)
        guided = estimate_marker_pose(uv, 0.05, cam(K), prior)
        worst_with_prior = max(worst_with_prior, rotation_angle(guided.T_cam_fid.R.T @ R))
    assert flipped_bare >= 5
    assert worst_with_prior < np.radians(10.0)


def test_board_pose_from_matched_points() -> None:
    K = make_K(800.0, (1024, 768))
    T = T_from_R_t(R_from_rotvec([0.3, -0.2, 0.1]), [0.05, 0.02, 0.8])
    gx, gy = np.meshgrid(np.arange(6) * 0.03, np.arange(4) * 0.03)
    P = np.c_[gx.ravel(), gy.ravel(), np.zeros(gx.size)]
    pc = (T[:3, :3] @ P.T + T[:3, 3:4]).T @ K.T
    uv = pc[:, :2] / pc[:, 2:3] + np.random.default_rng(3).normal(0, 0.05, (P.shape[0], 2))
    pose = estimate_board_pose(P, uv, cam(K))
    assert np.linalg.norm(pose.T_cam_fid.t - T[:3, 3]) < 1e-3
    assert pose.rms_px < 0.1


def test_missing_marker_names_what_was_seen(scene: tuple) -> None:
    fid, size, K, T, _ = scene
    other = MarkerFiducial("DICT_5X5_250", 9, 0.1)
    img = add_noise(render_marker(other, K, T, size), np.random.default_rng(4))
    with pytest.raises(FiducialNotFound, match=r"id 7 not found .*markers seen: \[9\]"):
        detect_marker(img, fid)
    blank = np.full((size[1], size[0]), 128, np.uint8)
    with pytest.raises(FiducialNotFound, match="no marker of that dictionary seen"):
        detect_marker(blank, fid)


def test_duplicate_marker_is_refused(scene: tuple) -> None:
    fid, size, K, _, _ = scene
    left = render_marker(fid, K, T_from_R_t(np.diag([1.0, -1, -1]), [-0.12, 0, 0.7]), size)
    right = render_marker(fid, K, T_from_R_t(np.diag([1.0, -1, -1]), [0.12, 0, 0.7]), size)
    img = np.minimum(left, right)
    with pytest.raises(DuplicateFiducial, match="seen 2 times"):
        detect_marker(add_noise(img, np.random.default_rng(5)), fid)


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (None, "got NoneType"),
        (np.zeros((4, 4, 3), np.uint8), r"shape is \(4, 4, 3\)"),
        (np.zeros((4, 4), np.float32), "dtype is float32"),
        (np.zeros((0, 4), np.uint8), "empty image"),
    ],
)
def test_corrupt_frames_are_named(image: object, match: str) -> None:
    with pytest.raises(CorruptFrame, match=match):
        check_grey_frame(image)


def test_frame_size_must_match_intrinsics() -> None:
    with pytest.raises(FrameSizeMismatch, match="frame is 320x240 px but the intrinsics are for"):
        check_grey_frame(np.zeros((240, 320), np.uint8), (640, 480))


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("DICT_9X9_1", 1, 0.1), "unknown ArUco dictionary"),
        (("DICT_5X5_250", 250, 0.1), "not in DICT_5X5_250"),
        (("DICT_5X5_250", 1, -0.1), "expected 0 < side"),
    ],
)
def test_bad_fiducial_spec(args: tuple, match: str) -> None:
    with pytest.raises(InvalidInput, match=match):
        MarkerFiducial(*args)


def test_bad_points_and_camera() -> None:
    P = marker_object_points(0.1)
    with pytest.raises(InvalidInput, match=r"expected \(M, 3\) and \(M, 2\)"):
        estimate_board_pose(P, np.zeros((3, 2)), cam(np.eye(3)))
    with pytest.raises(InvalidInput, match="camera matrix K"):
        cam(np.zeros((3, 3)))
    with pytest.raises(InvalidInput, match="7 coefficients"):
        CameraModel(np.eye(3), np.zeros(7), (640, 480))


def test_marker_object_points_follow_opencv_ippe_square_order() -> None:
    # Pins the convention: cv2's IPPE-square needs exactly this order, or the pose is garbage.
    K = make_K(600.0, (640, 480))
    T = T_from_R_t(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 0.5])
    P = marker_object_points(0.1)
    pc = (T[:3, :3] @ P.T + T[:3, 3:4]).T @ K.T
    uv = pc[:, :2] / pc[:, 2:3]
    ok, _, tvec = cv2.solvePnP(P, uv, K, DIST0, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    assert ok and np.allclose(tvec.ravel(), T[:3, 3], atol=1e-9)
    # Top-left in the image is the corner at (-s/2, +s/2): x right, y up on the marker.
    assert uv[0, 0] < uv[1, 0] and uv[0, 1] < uv[3, 1]


def test_roi_search_matches_full_frame_and_falls_back(scene: tuple) -> None:
    from registry.core.fiducial import roi_around

    fid, size, K, T, clean = scene
    img = add_noise(clean, np.random.default_rng(9))
    full = detect_marker(img, fid)
    roi = roi_around(true_corners(fid, K, T), size, 40)
    assert roi[2] - roi[0] < size[0] / 2
    np.testing.assert_allclose(detect_marker(img, fid, roi=roi), full, atol=1e-9)
    elsewhere = (0, 0, 60, 60)  # the marker is not in this window: the whole frame is searched
    np.testing.assert_allclose(detect_marker(img, fid, roi=elsewhere), full, atol=1e-9)
