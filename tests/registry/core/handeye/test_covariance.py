"""X's predicted covariance (from the bundle adjustment) against the truth of synthetic scenes.

With the noise model right, the squared Mahalanobis distance of the true X from the estimate
under the predicted covariance is chi-square with 6 degrees of freedom: mean 6. Over 20 seeds
the mean has a standard deviation of 0.77, so a covariance off by a factor of 1.5 in sigma (mean
2.7 or 13.5) fails. The noise is estimated from the data, so the covariance must be right with
the default options (which state 0.1 mm / 0.02 deg whatever the robot) and with a stated noise
that is wrong either way; before the estimate, the default options on a 0.5 mm / 0.1 deg robot
gave a sigma 4-5x too small (mean Mahalanobis^2 ~ 100).

12 seeds were too few: on seeds 300-311, eye-in-hand at 0.5 mm / 0.1 deg, even the exact noise
pinned with a linear loss and the true pixel sigma gives a mean of 8.5 (a 2.5-sigma draw), and
the estimate's 9.4 failed the bound as if it were ~25 % optimistic. With the exact noise seeds
312-359 give 5.7; the estimate gives 6.3 on seeds 500-539, and 7.4 on 300-319 where the exact
noise gives 6.9 (the estimated robot levels are 2-4 % low: half of it the weak prior's pull
toward the stated 0.1 mm / 0.02 deg).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from registry.core.handeye import RobotNoise, Setup, solve_hand_eye
from tests.registry.core.handeye.scenes import Array, make_scene

SEEDS = 20


def _mahalanobis2(X_est: Array, X_true: Array, cov: Array) -> float:
    """z^T C^-1 z for the right perturbation z with X_true = X_est @ exp(z)."""
    R = X_est[:3, :3]
    z = np.concatenate(
        [
            Rotation.from_matrix(R.T @ X_true[:3, :3]).as_rotvec(),
            R.T @ (X_true[:3, 3] - X_est[:3, 3]),
        ]
    )
    return float(z @ np.linalg.solve(cov, z))


EXACT_K = [0.0] * 9
"""The synthetic camera is known exactly: no intrinsics share."""


@pytest.mark.parametrize(
    ("setup", "sigma_mm", "sigma_deg"),
    [
        (Setup.EYE_IN_HAND, 0.05, 0.01),
        (Setup.EYE_TO_HAND, 0.05, 0.01),
        (Setup.EYE_IN_HAND, 0.5, 0.1),
        (Setup.EYE_TO_HAND, 0.5, 0.1),
    ],
)
@pytest.mark.parametrize("stated", [True, False], ids=["stated", "default"])
def test_predicted_covariance_matches_the_error(
    setup: Setup, sigma_mm: float, sigma_deg: float, stated: bool
) -> None:
    d2, sig_mm = [], []
    noise = RobotNoise(sigma_mm, sigma_deg) if stated else None
    for seed in range(SEEDS):
        sc = make_scene(
            np.random.default_rng(300 + seed),
            setup,
            20,
            robot_sigma_mm=sigma_mm,
            robot_sigma_deg=sigma_deg,
        )
        res = solve_hand_eye(
            setup,
            sc.T_base_flange,
            sc.observations,
            camera=sc.camera,
            robot_noise=noise,
            intrinsics_std=EXACT_K,
        )
        assert res.refinement is not None and res.selected.method == "refined"
        cov = np.array(res.refinement.x_covariance)
        d2.append(_mahalanobis2(res.transform.matrix, sc.X, cov))
        sig_mm.append(res.refinement.x_sigma_mm)
        assert np.allclose(res.refinement.x_sigma_mm, 1000 * np.sqrt(np.diag(cov)[3:]))
    assert 3.5 < np.mean(d2) < 9.0, f"mean squared Mahalanobis distance {np.mean(d2):.2f}"
    # The sigmas are the scale of the errors: sub-millimetre here, growing with robot noise.
    assert 0.005 < np.median(sig_mm) < 1.0


@pytest.mark.parametrize("factor", [0.1, 5.0])
def test_wrongly_stated_robot_noise_still_gives_an_honest_covariance(factor: float) -> None:
    # Data with 0.5 mm / 0.1 deg, stated 10x too low or 5x too high.
    d2 = []
    for seed in range(SEEDS):
        sc = make_scene(
            np.random.default_rng(400 + seed),
            Setup.EYE_TO_HAND,
            20,
            robot_sigma_mm=0.5,
            robot_sigma_deg=0.1,
            rows=6,
            cols=5,
        )
        res = solve_hand_eye(
            Setup.EYE_TO_HAND,
            sc.T_base_flange,
            sc.observations,
            camera=sc.camera,
            robot_noise=RobotNoise(0.5 * factor, 0.1 * factor),
            intrinsics_std=EXACT_K,
        )
        assert res.refinement is not None and res.selected.method == "refined"
        d2.append(_mahalanobis2(res.transform.matrix, sc.X, np.array(res.refinement.x_covariance)))
    assert 3.5 < np.mean(d2) < 9.0, f"mean squared Mahalanobis distance {np.mean(d2):.2f}"


def test_understated_pixel_noise_inflates_the_covariance() -> None:
    sc = make_scene(np.random.default_rng(7), Setup.EYE_IN_HAND, 20, pixel_sigma_px=0.15)
    sig = []
    for pixel_sigma in (0.15, 0.015):
        res = solve_hand_eye(
            Setup.EYE_IN_HAND,
            sc.T_base_flange,
            sc.observations,
            camera=sc.camera,
            robot_noise=RobotNoise(0.05, 0.01),
            pin_robot_noise=True,
            pixel_sigma_px=pixel_sigma,
            intrinsics_std=EXACT_K,
        )
        assert res.refinement is not None
        sig.append(max(res.refinement.x_sigma_mm))
        corner = res.refinement.noise_component("corners")
        assert corner.stated == pytest.approx(pixel_sigma)
        assert corner.used == pytest.approx(0.15, rel=0.1)
    # Stating a tenth of the true corner noise: its scale is a variance component estimated
    # from the residuals (as the robot's), so X's sigma is the honest one either way (before,
    # the reduced chi-square scaled it up to 4x, conservative but not honest).
    assert sig[1] == pytest.approx(sig[0], rel=0.1), sig
