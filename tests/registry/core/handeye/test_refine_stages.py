"""refine's three stages, each on its own: start, solve, package."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.handeye import RobotNoise, Setup
from registry.core.handeye.methods import run_methods
from registry.core.handeye.model import robot_side
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.refine import (
    Loss,
    estimate_pixel_sigma,
    package_refinement,
    refine,
    solve_bundle,
    start_bundle,
)
from tests.registry.core.handeye.scenes import make_scene

NOISE = RobotNoise(0.5, 0.1)


def _inputs() -> tuple:  # type: ignore[type-arg]
    sc = make_scene(np.random.default_rng(9), Setup.EYE_IN_HAND, 8, robot_sigma_mm=0.5)
    A = robot_side(Setup.EYE_IN_HAND, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    corners = pack_corners(sc.observations)
    start = run_methods(A, B, sc.camera, corners)[1]
    sigma = estimate_pixel_sigma(sc.camera, B, corners)
    return sc, corners, start, sigma


def test_start_is_the_methods_solution_with_zero_or_given_corrections() -> None:
    sc, corners, start, sigma = _inputs()
    args = (Setup.EYE_IN_HAND, sc.T_base_flange, start.X, start.Y, sc.camera, corners, NOISE)
    bundle, sig, p0 = start_bundle(*args, sigma)
    assert sig.shape == (len(corners.uv),) and np.all(sig == sigma)
    assert p0.shape == (bundle.shape[1],) and not p0.any()
    X, Y, _, _ = bundle.state(p0)
    np.testing.assert_allclose(X, start.X, atol=1e-12)
    np.testing.assert_allclose(Y, start.Y, atol=1e-12)
    warm = np.full((bundle.n_views, 6), 1e-4)
    _, _, p0w = start_bundle(*args, sigma, warm)
    np.testing.assert_allclose((p0w * bundle.scale)[12:].reshape(-1, 6), warm, rtol=1e-12)
    with pytest.raises(ValueError, match="finite and > 0"):
        start_bundle(*args, 0.0)


def test_solve_lowers_the_cost_and_package_reports_it() -> None:
    sc, corners, start, sigma = _inputs()
    args = (Setup.EYE_IN_HAND, sc.T_base_flange, start.X, start.Y, sc.camera, corners, NOISE)
    bundle, sig, p0 = start_bundle(*args, sigma)
    sol = solve_bundle(bundle, p0, Loss.LINEAR, 3.0)
    assert sol.success
    assert sol.cost < 0.5 * float(np.sum(bundle.fun(p0) ** 2))
    out = package_refinement(bundle, sol, sig, corners.views, NOISE, Loss.LINEAR, 3.0)
    assert out.cost == float(sol.cost) and np.array_equal(out.p, sol.x)
    assert out.corrections.shape == (bundle.n_views, 6)
    assert np.all(np.linalg.eigvalsh(out.x_covariance) > 0)
    # The three stages are refine: the same solution to the bit.
    whole = refine(*args, pixel_sigma_px=sigma, loss=Loss.LINEAR)
    assert np.array_equal(whole.X, out.X) and np.array_equal(whole.x_covariance, out.x_covariance)
