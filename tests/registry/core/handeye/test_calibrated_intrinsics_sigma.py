"""X's sigma is honest when the intrinsics were calibrated from the same images: the fast
version of ``bench_handeye_cross --intrinsics calibrated``.

Synthetic scenes (few views, a small board: the intrinsics are poorly determined, as on a real
cell), intrinsics calibrated by calwatch from the views' own corners, every view PnP'd with
them, and X solved with the calibration's stored covariance. Over the seeds the true X must lie
inside the predicted 95 % ellipsoid on most seeds and median(error)/median(sigma) be near 1;
with the intrinsics taken as exact (no share) the same errors fall outside — the share is what
makes the sigma honest here.
"""

from __future__ import annotations

import numpy as np

from registry.core.camera import CameraModel
from registry.core.handeye import RobotNoise, Setup, observation_from_corners, solve_hand_eye
from registry.core.intrinsics import ViewPoints, solve_intrinsics
from tests.benchmarks.bench_handeye_cross import CHI2_6_95, error_vector
from tests.registry.core.handeye.scenes import IMAGE_SIZE, make_scene

SEEDS = range(8)


def _maha_and_ratio(seed: int) -> tuple[float, float, float]:
    sc = make_scene(
        np.random.default_rng(700 + seed), Setup.EYE_IN_HAND, 10, pixel_sigma_px=0.3, rows=5,
        cols=4, max_tilt_deg=30.0,
    )  # fmt: skip
    views = [
        ViewPoints(f"v{i}", o.P_target, o.uv)
        for i, o in enumerate(sc.observations)
        if o.uv is not None and o.P_target is not None
    ]
    sol = solve_intrinsics(views, IMAGE_SIZE, reject_outliers=False)
    assert sol.covariance is not None
    cam = CameraModel(sol.K, sol.distortion, IMAGE_SIZE)
    obs = [observation_from_corners(v.image_points, v.object_points, cam) for v in views]
    kw = {"camera": cam, "robot_noise": RobotNoise(0.05, 0.01), "pin_robot_noise": True}
    stored = solve_hand_eye(
        Setup.EYE_IN_HAND, sc.T_base_flange, obs, intrinsics_covariance=sol.covariance, **kw
    )  # type: ignore[arg-type]
    exact = solve_hand_eye(Setup.EYE_IN_HAND, sc.T_base_flange, obs, intrinsics_std=[0.0] * 9, **kw)  # type: ignore[arg-type]
    out = []
    for res in (stored, exact):
        assert res.refinement is not None and res.selected.method == "refined"
        C = np.array(res.refinement.x_covariance)
        e = error_vector(res.transform.matrix, sc.X)
        out.append(float(e @ np.linalg.solve(C, e)))
    assert stored.refinement is not None and stored.refinement.intrinsics_source == "stored"
    e = error_vector(stored.transform.matrix, sc.X)
    C = np.array(stored.refinement.x_covariance)
    return out[0], out[1], float(np.linalg.norm(e[3:]) / np.sqrt(np.trace(C[3:, 3:])))


def test_sigma_with_the_stored_covariance_covers_the_intrinsics_error() -> None:
    got = [_maha_and_ratio(s) for s in SEEDS]
    stored = np.array([g[0] for g in got])
    exact = np.array([g[1] for g in got])
    z = np.array([g[2] for g in got])
    assert np.mean(stored <= CHI2_6_95) >= 0.75, stored
    assert 0.5 < float(np.median(z)) < 1.3, z  # an honest 3-D sigma gives ~0.89
    # Without the share the same errors are far outside: the stored covariance is what covers them.
    assert np.mean(exact <= CHI2_6_95) < np.mean(stored <= CHI2_6_95), exact
    assert np.median(exact) > 2 * np.median(stored)
