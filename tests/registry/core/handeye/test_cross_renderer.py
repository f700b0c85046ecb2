"""Hand-eye on the independent renderer (tests/render2): the fast version of bench_handeye_cross.

Three seeds of the second renderer's eye-in-hand cell (strong radtan k1 = -0.35, ChArUco 9x6
25/18 mm legacy, 14 views, robot noise 0.05 mm / 0.01 deg reported as KUKA rows), corners
detected with the true intrinsics (refined in undistorted patches), ``solve_hand_eye`` with
default options. Lenient, but it fails when calwatch loses to the closed forms on data it was
not tuned to: calwatch's median translation error must be within 1.5x the best closed-form
method's median (the benchmark, 20 seeds, is the place for the real ratio), and the true X
must lie inside calwatch's 99 % ellipsoid (6-dof chi-square 16.8) on at least 2 of 3 seeds.
Rendered sets are cached in pytest's cache directory: a rerun only detects and solves.
"""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.handeye import Setup, solve_hand_eye
from registry.core.handeye.opencv_adapter import Method
from tests.benchmarks.bench_handeye_cross import CHI2_6_99, error_vector
from tests.benchmarks.cross_data import render2_set
from tests.registry.core.handeye.scenes import x_error

SEEDS = (0, 1, 2)
N_VIEWS = 14


@pytest.mark.slow
def test_calwatch_holds_its_own_on_the_independent_renderer(
    pytestconfig: pytest.Config, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert pytestconfig.cache is not None
    monkeypatch.setenv("CALWATCH_BENCH_CACHE", str(pytestconfig.cache.mkdir("render2")))
    calwatch, best, inside = [], [], 0
    per_method: dict[str, list[float]] = {}
    for seed in SEEDS:
        data = render2_set(seed, n_views=N_VIEWS)
        poses = data.report(np.random.default_rng(500 + seed), 0.05, 0.01)
        # The renderer's intrinsics are exact: no intrinsics share, so an optimistic sigma shows.
        exact_k = [0.0] * (4 + data.camera.dist.size)
        res = solve_hand_eye(
            Setup.EYE_IN_HAND,
            list(poses),
            data.observations(),
            camera=data.camera,
            intrinsics_std=exact_k,
        )
        calwatch.append(x_error(res.transform.matrix, data.X)[0])
        for m in res.methods:
            if m.transform is not None:
                per_method.setdefault(m.method, []).append(x_error(m.transform.matrix, data.X)[0])
        assert res.refinement is not None
        C = np.array(res.refinement.x_covariance)
        e = error_vector(res.transform.matrix, data.X)
        inside += int(e @ np.linalg.solve(C, e) <= CHI2_6_99)
    closed = {k: v for k, v in per_method.items() if k in {m.value for m in Method}}
    best = min(float(np.median(v)) for v in closed.values())
    assert np.median(calwatch) <= 1.5 * best, f"calwatch {calwatch} mm, best median {best:.4f}"
    assert inside >= 2, f"truth inside the 99 % ellipsoid on {inside} of {len(SEEDS)} seeds"
