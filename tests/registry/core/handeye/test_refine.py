from __future__ import annotations

import numpy as np
import pytest

from registry.core.handeye import RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.methods import run_methods
from registry.core.handeye.model import robot_side
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.refine import Loss, estimate_pixel_sigma, refine
from tests.registry.core.handeye.scenes import make_scene, x_error

SEEDS = range(5)


def _medians(setup: Setup, sigma_mm: float, sigma_deg: float) -> tuple[dict[str, np.ndarray], ...]:
    errs: dict[str, list[tuple[float, float]]] = {}
    for seed in SEEDS:
        sc = make_scene(
            np.random.default_rng(500 + seed),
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
            robot_noise=RobotNoise(sigma_mm, sigma_deg),
        )
        assert res.selected.method == "refined"
        for m in res.methods:
            assert m.transform is not None
            errs.setdefault(m.method, []).append(x_error(m.transform.matrix, sc.X))
        errs.setdefault("refined", []).append(x_error(res.transform.matrix, sc.X))
    med = {k: np.median(np.array(v), axis=0) for k, v in errs.items()}
    methods = {k: v for k, v in med.items() if k != "refined"}
    return med, methods


@pytest.mark.parametrize("setup", list(Setup))
def test_refinement_beats_the_best_method_at_low_robot_noise(setup: Setup) -> None:
    med, methods = _medians(setup, 0.05, 0.01)
    best_mm = min(v[0] for v in methods.values())
    best_deg = min(v[1] for v in methods.values())
    assert med["refined"][0] < best_mm, (med["refined"], best_mm)
    assert med["refined"][1] < best_deg, (med["refined"], best_deg)


def _combined(e: np.ndarray) -> float:
    """Error at the working distance, mm: translation plus rotation times 550 mm."""
    return float(e[0] + np.radians(e[1]) * 550.0)


@pytest.mark.parametrize("setup", list(Setup))
def test_refinement_is_no_worse_at_high_robot_noise(setup: Setup) -> None:
    # Five seeds make per-component medians noisy, and the best of seven methods per component
    # is picked with hindsight; compare the combined error at the working distance instead.
    med, methods = _medians(setup, 0.5, 0.1)
    best = min(_combined(v) for v in methods.values())
    assert _combined(med["refined"]) <= best, (med, best)


@pytest.mark.parametrize("setup", list(Setup))
def test_analytic_jacobian_matches_finite_differences(setup: Setup) -> None:
    sc = make_scene(np.random.default_rng(9), setup, 8, robot_sigma_mm=0.5, robot_sigma_deg=0.1)
    A = robot_side(setup, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    corners = pack_corners(sc.observations)
    start = run_methods(A, B, sc.camera, corners)[1]
    assert start.X is not None and start.Y is not None
    sigma = estimate_pixel_sigma(sc.camera, B, corners)
    assert 0.1 < sigma < 0.2  # the scene's corner noise is 0.15 px
    kw = dict(robot_noise=RobotNoise(0.5, 0.1), pixel_sigma_px=sigma, loss=Loss.LINEAR)
    a = refine(setup, sc.T_base_flange, start.X, start.Y, sc.camera, corners, **kw)  # type: ignore[arg-type]
    n = refine(
        setup,
        sc.T_base_flange,
        start.X,
        start.Y,
        sc.camera,
        corners,
        analytic_jacobian=False,
        **kw,  # type: ignore[arg-type]
    )
    assert a.success and n.success
    assert abs(a.cost - n.cost) < 1e-4 * a.cost
    d_mm, d_deg = x_error(a.X, n.X)
    assert d_mm < 1e-3 and d_deg < 1e-4
    # Robot corrections stay within a few sigma of the stated noise.
    assert a.prior_rms < 2.0
    assert np.abs(a.corrections[:, 3:]).max() < 5 * 0.5e-3


def test_trusting_the_robot_exactly_is_worse_at_high_noise() -> None:
    # PITFALLS: a refinement that treats noisy robot poses as exact makes X worse.
    errs_prior, errs_exact = [], []
    for seed in range(3):
        sc = make_scene(
            np.random.default_rng(700 + seed),
            Setup.EYE_IN_HAND,
            20,
            robot_sigma_mm=0.5,
            robot_sigma_deg=0.1,
        )
        A = robot_side(sc.setup, sc.T_base_flange)
        B = np.array([o.T_cam_target for o in sc.observations])
        corners = pack_corners(sc.observations)
        start = run_methods(A, B, sc.camera, corners)[1]
        assert start.X is not None and start.Y is not None
        for noise, errs in ((RobotNoise(0.5, 0.1), errs_prior), (RobotNoise(0.0, 0.0), errs_exact)):
            r = refine(
                sc.setup, sc.T_base_flange, start.X, start.Y, sc.camera, corners, noise, 0.15
            )
            errs.append(x_error(r.X, sc.X)[1])
    assert np.median(errs_prior) < np.median(errs_exact)


@pytest.mark.parametrize("loss", [Loss.SOFT_L1, Loss.HUBER])
def test_robust_loss_resists_gross_corner_outliers(loss: Loss) -> None:
    sc = make_scene(
        np.random.default_rng(41), Setup.EYE_TO_HAND, 12, robot_sigma_mm=0.05, robot_sigma_deg=0.01
    )
    A = robot_side(sc.setup, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    corners = pack_corners(sc.observations)
    bad = np.random.default_rng(0).choice(len(corners.uv), 15, replace=False)
    corners.uv[bad] += 25.0  # 15 of 576 corners mis-detected by 25 px
    start = run_methods(A, B, sc.camera, corners)[1]
    assert start.X is not None and start.Y is not None
    noise = RobotNoise(0.05, 0.01)
    plain = refine(
        sc.setup, sc.T_base_flange, start.X, start.Y, sc.camera, corners, noise, 0.15, Loss.LINEAR
    )
    robust = refine(
        sc.setup, sc.T_base_flange, start.X, start.Y, sc.camera, corners, noise, 0.15, loss
    )
    assert x_error(robust.X, sc.X)[0] < 0.5 * x_error(plain.X, sc.X)[0]
