from __future__ import annotations

import numpy as np
import pytest

from registry.core.frames import T_from_R_t
from registry.core.handeye.methods import check_solution, run_methods
from registry.core.handeye.model import Setup, robot_side
from registry.core.handeye.opencv_adapter import Method
from registry.core.handeye.projection import pack_corners
from tests.registry.core.handeye.scenes import assert_close, make_scene

# ANDREFF and LI are 3-15x worse in translation than the others (PITFALLS).
TOLERANCE_MM = {Method.ANDREFF: 3.0, Method.LI: 5.0}


@pytest.mark.parametrize("setup", list(Setup))
def test_every_opencv_method_recovers_X_on_noisy_data(setup: Setup) -> None:
    sc = make_scene(np.random.default_rng(11), setup, robot_sigma_mm=0.05, robot_sigma_deg=0.01)
    A = robot_side(setup, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    solutions = run_methods(A, B, sc.camera, pack_corners(sc.observations))
    assert [s.method for s in solutions] == list(Method)
    for s in solutions:
        assert s.ok and s.X is not None and s.residuals is not None, s.failure
        assert_close(s.X, sc.X, TOLERANCE_MM.get(s.method, 1.0), 0.1)
        assert s.residuals.reprojection_rms_px is not None


def test_check_solution_fails_nan_reflection_and_non_rotation() -> None:
    nan = np.full((4, 4), np.nan)
    assert check_solution(nan) == (None, "result contains NaN or infinity")
    refl = T_from_R_t(np.diag([1.0, 1.0, -1.0]), [0, 0, 0])
    X, why = check_solution(refl)
    assert X is None and why is not None and "reflection" in why
    skew = np.eye(4)
    skew[0, 1] = 0.1
    X, why = check_solution(skew)
    assert X is None and why is not None and "not a rotation" in why


def test_degenerate_motion_failures_are_reported_not_raised() -> None:
    sc = make_scene(np.random.default_rng(3), Setup.EYE_IN_HAND, motion="translation-only")
    A = robot_side(Setup.EYE_IN_HAND, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    solutions = run_methods(A, B)
    failed = [s for s in solutions if not s.ok]
    assert failed, "translation-only motion should make at least one method fail"
    for s in failed:
        assert s.X is None and s.failure
