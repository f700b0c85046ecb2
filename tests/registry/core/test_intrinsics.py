"""Intrinsics: published references on real images, ground truth on synthetic projections.

Corners here are detected with plain OpenCV calls so that the solver is tested on its own; the
detection module has tests of its own.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from registry.core.distortion import DistortionModel
from registry.core.intrinsics import (
    IntrinsicsQuality,
    ViewPoints,
    coverage_of,
    solve_intrinsics,
)
from registry.core.rotations import R_from_euler
from registry.errors import CalibrationError, InvalidInput


def chessboard_views(folder: Path) -> list[ViewPoints]:
    objp = np.zeros((54, 3))
    objp[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
    views = []
    for f in sorted(folder.glob("left*.jpg")):
        g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(g, (9, 6))
        assert ok, f
        c = cv2.cornerSubPix(
            g, c, (11, 11), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)
        )
        views.append(ViewPoints(f.stem, objp, c.reshape(-1, 2).astype(np.float64)))
    return views


def test_opencv_9x6_set_reproduces_left_intrinsics_yml(shared_data: Path) -> None:
    views = chessboard_views(shared_data / "opencv_samples_chessboard_9x6")
    sol = solve_intrinsics(views, (640, 480), fix_aspect_ratio=True)
    # Reference B of PROVENANCE.md: f 535.9157, c (342.2832, 235.5708), avg error 0.3926 px.
    assert abs(sol.K[0, 0] - 535.9157) < 0.5
    assert sol.K[0, 0] == sol.K[1, 1]
    assert abs(sol.K[0, 2] - 342.2832) < 0.5
    assert abs(sol.K[1, 2] - 235.5708) < 0.5
    assert abs(sol.rms_px - 0.3926) < 0.03
    assert len(sol.views_used) == 13 and sol.views_rejected == ()
    # left02 is the worst view in the reference too (1.18 px): kept, since it is not extreme.
    assert max(sol.per_view_rms_px, key=sol.per_view_rms_px.__getitem__) == "left02"
    assert sol.quality is IntrinsicsQuality.ACCEPTABLE
    assert np.all(sol.K_std > 0) and sol.K_std[0] < 2.0


def test_opencv_charuco_tutorial_set_within_1p5_percent(shared_data: Path) -> None:
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    board = cv2.aruco.CharucoBoard((5, 7), 0.04, 0.02, d)
    detector = cv2.aruco.CharucoDetector(board)
    views = []
    for f in sorted((shared_data / "opencv_contrib_charuco_calib").glob("img_*.jpg")):
        cc, ci, _, _ = detector.detectBoard(cv2.imread(str(f), cv2.IMREAD_GRAYSCALE))
        obj, img = board.matchImagePoints(cc, ci)
        views.append(ViewPoints(f.stem, obj.reshape(-1, 3), img.reshape(-1, 2)))
    sol = solve_intrinsics(views, (640, 480))
    # tutorial_camera_charuco.yml: fx 452.5107, fy 456.7671 (4 views: expect +-1.5 %).
    assert abs(sol.K[0, 0] / 452.5107 - 1) < 0.015
    assert abs(sol.K[1, 1] / 456.7671 - 1) < 0.015
    assert sol.rms_px < 0.3


K_TRUE = np.array([[800.0, 0, 330.0], [0, 805.0, 242.0], [0, 0, 1]])
D_TRUE = np.array([-0.21, 0.09, 0.0008, -0.0005, -0.02])


def synthetic_views(
    rng: np.random.Generator, n: int = 14, noise_px: float = 0.1, fisheye: bool = False
) -> list[ViewPoints]:
    objp = np.zeros((9 * 6, 3))
    objp[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.03
    objp[:, :2] -= objp[:, :2].mean(axis=0)
    views = []
    while len(views) < n:
        R = R_from_euler(rng.uniform(-35, 35, 3), "XYZ", intrinsic=True, degrees=True)
        t = np.array([*rng.uniform(-0.08, 0.08, 2), rng.uniform(0.35, 0.6)])
        rvec = cv2.Rodrigues(R)[0]
        if fisheye:
            uv, _ = cv2.fisheye.projectPoints(objp.reshape(-1, 1, 3), rvec, t, K_TRUE, D_TRUE[:4])
        else:
            uv, _ = cv2.projectPoints(objp, rvec, t, K_TRUE, D_TRUE)
        uv = uv.reshape(-1, 2)
        if np.any(uv < 5) or np.any(uv[:, 0] > 635) or np.any(uv[:, 1] > 475):
            continue
        views.append(ViewPoints(f"v{len(views)}", objp, uv + rng.normal(0, noise_px, uv.shape)))
    return views


def test_synthetic_ground_truth_is_recovered() -> None:
    rng = np.random.default_rng(7)
    sol = solve_intrinsics(synthetic_views(rng), (640, 480))
    np.testing.assert_allclose(np.diag(sol.K)[:2], [800.0, 805.0], rtol=2e-3)
    # 0.1 px per axis is 0.14 px per point, less the few degrees of freedom the fit absorbs.
    assert abs(sol.rms_px - 0.1 * np.sqrt(2)) < 0.01
    assert sol.quality is IntrinsicsQuality.GOOD
    # The reported standard deviations are honest: truth within 4 sigma.
    err = np.abs(
        np.array([sol.K[0, 0], sol.K[1, 1], sol.K[0, 2], sol.K[1, 2]]) - [800, 805, 330, 242]
    )
    assert np.all(err < 4 * sol.K_std)


def test_fisheye_model() -> None:
    rng = np.random.default_rng(8)
    sol = solve_intrinsics(
        synthetic_views(rng, fisheye=True), (640, 480), model=DistortionModel.FISHEYE
    )
    assert sol.distortion.shape == (4,)
    np.testing.assert_allclose(np.diag(sol.K)[:2], [800.0, 805.0], rtol=5e-3)


def test_a_bad_view_is_rejected_and_both_solutions_are_reported() -> None:
    rng = np.random.default_rng(9)
    views = synthetic_views(rng)
    bad = views[3]
    views[3] = ViewPoints(bad.name, bad.object_points, bad.image_points + rng.normal(0, 4, (54, 2)))
    sol = solve_intrinsics(views, (640, 480))
    assert [r.name for r in sol.views_rejected] == ["v3"]
    assert "outlier" in sol.views_rejected[0].reason
    assert sol.without_rejection is not None
    assert sol.without_rejection.rms_px > 3 * sol.rms_px
    np.testing.assert_allclose(sol.K[0, 0], 800.0, rtol=2e-3)
    kept = solve_intrinsics(views, (640, 480), reject_outliers=False)
    assert kept.views_rejected == () and "v3" in kept.views_used


def test_weak_views_are_dropped_and_named() -> None:
    rng = np.random.default_rng(10)
    views = synthetic_views(rng)
    views.append(ViewPoints("weak", views[0].object_points[:4], views[0].image_points[:4]))
    sol = solve_intrinsics(views, (640, 480))
    assert sol.views_rejected[0].name == "weak"
    assert any("weak" in w for w in sol.warnings)


def test_poor_coverage_is_warned() -> None:
    rng = np.random.default_rng(11)
    views = synthetic_views(rng)
    # Keep only the corners in the upper-left quarter of the image.
    crop = []
    for v in views:
        m = (v.image_points[:, 0] < 320) & (v.image_points[:, 1] < 240)
        if m.sum() >= 8:
            crop.append(ViewPoints(v.name, v.object_points[m], v.image_points[m]))
    assert coverage_of(crop, (640, 480)) <= 0.25
    sol = solve_intrinsics(crop, (640, 480), reject_outliers=False)
    assert any("poor image coverage" in w for w in sol.warnings)


def test_too_few_views_and_bad_shapes_are_refused() -> None:
    rng = np.random.default_rng(12)
    views = synthetic_views(rng, n=2)
    with pytest.raises(CalibrationError, match="only 2 usable views"):
        solve_intrinsics(views, (640, 480))
    v = views[0]
    with pytest.raises(InvalidInput, match=r"image_points shape \(53, 2\)"):
        solve_intrinsics([ViewPoints("x", v.object_points, v.image_points[:53])], (640, 480))
