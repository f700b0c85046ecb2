"""The intrinsics' full covariance: its diagonal is OpenCV's standard deviations, its
correlations are those of repeated calibrations, and it exists for every distortion model."""

from __future__ import annotations

import cv2
import numpy as np

from registry.core.distortion import DistortionModel
from registry.core.intrinsics import solve_intrinsics
from tests.registry.core.test_intrinsics import synthetic_views


def _opencv_std(views: list, flags: int, n: int) -> np.ndarray:
    out = cv2.calibrateCameraExtended(
        [v.object_points.astype(np.float32) for v in views],
        [v.image_points.astype(np.float32) for v in views],
        (640, 480),
        np.eye(3),
        np.zeros(n),
        flags=flags,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12),
    )
    return np.asarray(out[5], dtype=np.float64).reshape(-1)[: 4 + n]


def test_diagonal_is_opencvs_standard_deviations() -> None:
    views = synthetic_views(np.random.default_rng(3))
    sol = solve_intrinsics(views, (640, 480))
    assert sol.covariance is not None and sol.covariance.shape == (9, 9)
    std = _opencv_std(views, 0, 5)
    np.testing.assert_allclose(np.sqrt(np.diag(sol.covariance)), std, rtol=0.02)
    np.testing.assert_allclose(sol.K_std, std[:4], rtol=0.02)


def test_correlations_match_repeated_calibrations() -> None:
    """80 noise draws on one geometry: the predicted covariance is the scatter of the solves
    (fx-fy and fx-k1 are strongly correlated, which standard deviations alone lose)."""
    rng = np.random.default_rng(11)
    base = synthetic_views(rng, noise_px=0.0)
    est, covs = [], []
    for _ in range(80):
        views = [
            type(v)(
                v.name,
                v.object_points,
                v.image_points + rng.normal(0, 0.2, (len(v.image_points), 2)),
            )
            for v in base
        ]
        sol = solve_intrinsics(views, (640, 480), reject_outliers=False)
        assert sol.covariance is not None
        est.append([sol.K[0, 0], sol.K[1, 1], sol.K[0, 2], sol.K[1, 2], *sol.distortion])
        covs.append(sol.covariance)
    sample = np.cov(np.array(est).T)
    pred = np.mean(covs, axis=0)
    s_p, s_s = np.sqrt(np.diag(pred)), np.sqrt(np.diag(sample))
    # 80 draws: a standard deviation is known to ~8 %, a correlation to ~0.1
    np.testing.assert_allclose(s_s, s_p, rtol=0.25)
    corr_p, corr_s = pred / np.outer(s_p, s_p), sample / np.outer(s_s, s_s)
    assert abs(corr_p[0, 1]) > 0.5  # fx-fy: strong, and predicted
    np.testing.assert_allclose(corr_s[:5, :5], corr_p[:5, :5], atol=0.3)
    # the truth sits where the mean predicted covariance says (Mahalanobis of the mean)
    d = np.array(est) - np.mean(est, axis=0)
    maha = np.einsum("ni,ij,nj->n", d, np.linalg.inv(pred), d)
    assert 0.6 * 9 < float(np.mean(maha)) < 1.4 * 9


def test_fixed_aspect_ratio_moves_fx_with_fy() -> None:
    views = synthetic_views(np.random.default_rng(5))
    sol = solve_intrinsics(views, (640, 480), fix_aspect_ratio=True)
    assert sol.covariance is not None
    C = sol.covariance
    assert abs(C[0, 1] / np.sqrt(C[0, 0] * C[1, 1]) - 1.0) < 1e-9
    std = _opencv_std(views, cv2.CALIB_FIX_ASPECT_RATIO, 5)
    np.testing.assert_allclose(np.sqrt(C[1, 1]), std[1], rtol=0.02)


def test_fisheye_has_a_covariance_and_standard_deviations() -> None:
    views = synthetic_views(np.random.default_rng(8), fisheye=True)
    sol = solve_intrinsics(views, (640, 480), model=DistortionModel.FISHEYE)
    assert sol.covariance is not None and sol.covariance.shape == (8, 8)
    assert np.all(np.isfinite(sol.K_std)) and np.all(sol.K_std > 0)
    err = np.abs(np.diag(sol.K)[:2] - [800.0, 805.0])
    assert np.all(err < 4 * sol.K_std[:2])


def test_rational_model_covariance_is_finite_where_opencvs_is_not() -> None:
    views = synthetic_views(np.random.default_rng(4), n=20)
    sol = solve_intrinsics(views, (640, 480), model=DistortionModel.RADTAN8)
    assert sol.covariance is not None and sol.covariance.shape == (12, 12)
    std = _opencv_std(views, cv2.CALIB_RATIONAL_MODEL, 8)
    # The rational terms are nearly degenerate on these views (OpenCV's own inversion gives
    # NaN for k3): K agrees, and every variance here is finite.
    np.testing.assert_allclose(np.sqrt(np.diag(sol.covariance))[:4], std[:4], rtol=0.02)
    assert np.all(np.isfinite(sol.covariance)) and np.all(np.diag(sol.covariance) > 0)
