"""The intrinsics' share of X's uncertainty: propagation and the covariance derived from views."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from registry.core.camera import CameraModel, DistortionFamily
from registry.core.handeye import RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.intrinsics_share import (
    IntrinsicsSource,
    intrinsics_parameters,
    intrinsics_prior,
    intrinsics_x_covariance,
    views_intrinsics_covariance,
)
from registry.core.handeye.methods import run_methods
from registry.core.handeye.model import Camera, robot_side
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.refine import Loss, refine
from registry.core.handeye.residuals import batch_inv
from registry.core.intrinsics import ViewPoints, solve_intrinsics
from registry.errors import InvalidInput
from tests.registry.core.handeye.scenes import IMAGE_SIZE, K_DEFAULT, make_scene

SIG_PX = 0.15


@pytest.fixture(scope="module")
def solved():  # type: ignore[no-untyped-def]
    setup = Setup.EYE_IN_HAND
    sc = make_scene(np.random.default_rng(31), setup, 14, pixel_sigma_px=SIG_PX, rows=6, cols=5)
    A = robot_side(setup, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    c = pack_corners(sc.observations)
    start = run_methods(A, B, sc.camera, c)[1]
    assert start.X is not None and start.Y is not None
    noise = RobotNoise(0.05, 0.01)
    ref = refine(
        setup, sc.T_base_flange, start.X, start.Y, sc.camera, c, noise, SIG_PX, Loss.LINEAR
    )
    return sc, B, c, noise, ref


def test_propagation_matches_re_solves_with_perturbed_intrinsics(solved) -> None:  # type: ignore[no-untyped-def]
    # One intrinsic at a time moved by a realistic error (fx by 1 px, k1 by 1e-3): the change of
    # the refined X predicted by the implicit-function sensitivity matches a full re-solve.
    sc, _, c, noise, ref = solved
    n_k = intrinsics_parameters(sc.camera)
    assert n_k == 9
    for j, h in [(0, 1.0), (2, 1.0), (4, 1e-3)]:
        sigma_k = np.zeros((n_k, n_k))
        sigma_k[j, j] = h**2
        cov = intrinsics_x_covariance(ref.bundle, ref.p, ref.info_inv, sigma_k)
        K, d = sc.camera.K.copy(), sc.camera.dist.copy()
        if j == 0:
            K[0, 0] += h
        elif j == 2:
            K[0, 2] += h
        else:
            d[0] += h
        moved = refine(
            sc.setup,
            sc.T_base_flange,
            ref.X,
            ref.Y,
            Camera(K, d),
            c,
            noise,
            SIG_PX,
            Loss.LINEAR,
            corrections0=ref.corrections,
        )
        D = batch_inv(ref.X[None])[0] @ moved.X
        dt_mm = 1000.0 * np.linalg.norm(D[:3, 3])
        assert dt_mm > 0.005, j  # the intrinsic matters
        assert 1000.0 * np.sqrt(np.trace(cov[3:, 3:])) == pytest.approx(dt_mm, rel=0.05), j


def test_covariance_from_views_matches_opencv(solved) -> None:  # type: ignore[no-untyped-def]
    # As if K were calibrated from these views: OpenCV's calibrateCameraExtended on the same
    # corners reports standard deviations of (fx, fy, cx, cy, k1, k2, p1, p2, k3).
    sc, B, c, _, ref = solved
    cov = views_intrinsics_covariance(ref.bundle, B[c.views])
    ours = np.sqrt(np.diag(cov))
    obj = [o.P_target.astype(np.float32) for o in sc.observations]
    img = [o.uv.astype(np.float32) for o in sc.observations]
    out = cv2.calibrateCameraExtended(
        obj,
        img,
        IMAGE_SIZE,
        sc.camera.K.copy(),
        sc.camera.dist[:5].copy(),
        flags=cv2.CALIB_USE_INTRINSIC_GUESS,
    )
    rms, std = out[0], np.asarray(out[5]).ravel()[:9]
    # OpenCV scales by its own residual RMS; ours by the stated 0.15 px corner sigma.
    assert rms == pytest.approx(SIG_PX * np.sqrt(2), rel=0.15)
    np.testing.assert_allclose(ours, std * SIG_PX * np.sqrt(2) / rms, rtol=0.15)


def test_the_split_is_reported_and_an_exact_camera_adds_nothing() -> None:
    sc = make_scene(np.random.default_rng(32), Setup.EYE_TO_HAND, 12, rows=6, cols=5)
    kw = {"camera": sc.camera, "robot_noise": RobotNoise(0.05, 0.01), "pin_robot_noise": True}
    exact = solve_hand_eye(
        Setup.EYE_TO_HAND, sc.T_base_flange, sc.observations, intrinsics_std=[0.0] * 9, **kw
    )  # type: ignore[arg-type]
    unknown = solve_hand_eye(Setup.EYE_TO_HAND, sc.T_base_flange, sc.observations, **kw)  # type: ignore[arg-type]
    assert exact.refinement is not None and unknown.refinement is not None
    e, u = exact.refinement, unknown.refinement
    assert e.x_sigma_intrinsics_mm == (0.0, 0.0, 0.0) and e.x_sigma_mm == e.x_sigma_data_mm
    assert e.intrinsics_covariance == "given"
    assert "derived from the 12 hand-eye views" in u.intrinsics_covariance
    assert max(u.x_sigma_intrinsics_mm) > 0.0
    total = np.hypot(np.array(u.x_sigma_data_mm), np.array(u.x_sigma_intrinsics_mm))
    # Diagonals add (the two parts are independent): the total is their quadrature sum.
    np.testing.assert_allclose(u.x_sigma_mm, total, rtol=1e-9)
    assert u.to_dict()["x_sigma_intrinsics_mm"] == list(u.x_sigma_intrinsics_mm)


def test_a_stored_covariance_is_used_with_its_correlations() -> None:
    """The calibration's full covariance: its diagonal alone gives what the same standard
    deviations give; the correlations (here those of a real calibration of these views) change
    the share, and the summary says the covariance was stored."""
    sc = make_scene(np.random.default_rng(33), Setup.EYE_IN_HAND, 12, rows=6, cols=5)
    views = [
        ViewPoints(f"v{i}", o.P_target, o.uv)
        for i, o in enumerate(sc.observations)
        if o.uv is not None and o.P_target is not None
    ]
    C = solve_intrinsics(views, IMAGE_SIZE).covariance
    assert C is not None and C.shape == (9, 9)
    kw = {"camera": sc.camera, "robot_noise": RobotNoise(0.05, 0.01), "pin_robot_noise": True}

    def share(**extra: object) -> tuple[np.ndarray, str, str]:
        res = solve_hand_eye(Setup.EYE_IN_HAND, sc.T_base_flange, sc.observations, **kw, **extra)  # type: ignore[arg-type]
        assert res.refinement is not None
        r = res.refinement
        return np.array(r.x_sigma_intrinsics_mm), r.intrinsics_source, r.intrinsics_covariance

    stated, src_s, _ = share(intrinsics_std=list(np.sqrt(np.diag(C))))
    diag, src_d, text = share(intrinsics_covariance=np.diag(np.diag(C)))
    full, _, _ = share(intrinsics_covariance=C)
    assert (src_s, src_d) == ("stated", "stored") and "stored with the intrinsics" in text
    np.testing.assert_allclose(diag, stated, rtol=1e-9)
    assert np.max(np.abs(full / diag - 1.0)) > 0.05  # the correlations matter


def test_prior_refuses_what_does_not_fit_and_says_why_it_derives() -> None:
    radtan = CameraModel(np.array(K_DEFAULT), np.zeros(5), IMAGE_SIZE)
    with pytest.raises(InvalidInput, match="expected 9"):
        intrinsics_prior(radtan, None, np.eye(8))
    with pytest.raises(InvalidInput, match="not both"):
        intrinsics_prior(radtan, [1.0] * 9, np.eye(9))
    assert intrinsics_prior(radtan, None, np.eye(9)).source is IntrinsicsSource.STORED
    assert intrinsics_prior(radtan, None, None).source is IntrinsicsSource.DERIVED
    fisheye = CameraModel(np.array(K_DEFAULT), np.zeros(4), IMAGE_SIZE, DistortionFamily.FISHEYE)
    p = intrinsics_prior(fisheye, None, np.eye(8))
    assert p.source is IntrinsicsSource.DERIVED and p.sigma_k is None
    assert "fisheye model with 4 coefficients is not propagated" in p.note
