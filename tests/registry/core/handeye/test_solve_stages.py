"""Each stage of ``solve_hand_eye`` on its own: screen, reject outliers, select, refine or keep,
package."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.handeye import RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.diagnostics import Code, Severity
from registry.core.handeye.intrinsics_share import IntrinsicsPrior, IntrinsicsSource
from registry.core.handeye.model import ViewObservation
from registry.core.handeye.refine import Loss
from registry.core.handeye.solve import (
    package,
    refine_or_keep,
    reject_outliers,
    screen,
    select_method,
)
from registry.errors import CalibrationError, InvalidInput
from tests.registry.core.handeye.scenes import make_scene

SETUP = Setup.EYE_IN_HAND


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return make_scene(np.random.default_rng(41), SETUP, 12, rows=6, cols=5)


def _weakened(sc) -> list[ViewObservation | None]:  # type: ignore[no-untyped-def]
    obs: list[ViewObservation | None] = list(sc.observations)
    o = obs[3]
    assert o is not None and o.uv is not None and o.P_target is not None
    obs[3] = ViewObservation(o.T_cam_target, o.uv[:5], o.P_target[:5])
    obs[4] = None
    return obs


def test_screen_drops_weak_views_and_refuses_too_few(scene) -> None:  # type: ignore[no-untyped-def]
    data = screen(SETUP, scene.T_base_flange, _weakened(scene), scene.camera, None, 10)
    assert 3 not in data.used and 4 not in data.used and len(data.used) == 10
    assert [w.index for w in data.weak] == [3, 4]  # weak, and target not found
    assert not data.structural and data.camera is not None
    with pytest.raises(InvalidInput, match="12 robot poses but 11 observations"):
        screen(SETUP, scene.T_base_flange, scene.observations[:11], scene.camera, None, 10)
    with pytest.raises(CalibrationError, match="only 2 usable views"):
        few = [*scene.observations[:2], *[None] * 10]
        screen(SETUP, scene.T_base_flange, few, scene.camera, None, 10)


def test_reject_outliers_finds_a_stale_pose(scene) -> None:  # type: ignore[no-untyped-def]
    Tbf = scene.T_base_flange.copy()
    Tbf[6, :3, 3] += [0.03, -0.02, 0.01]  # a pose 38 mm off: stale
    data = screen(SETUP, Tbf, scene.observations, scene.camera, None, 10)
    inliers, rejected, diags = reject_outliers(data, None)
    assert 6 not in inliers and [r.index for r in rejected] == [6]
    assert any(d.code is Code.SAMPLE_OUTLIER for d in diags)
    clean = screen(SETUP, scene.T_base_flange, scene.observations, scene.camera, None, 10)
    assert reject_outliers(clean, None)[0] == clean.used


def test_select_picks_the_lowest_reprojection(scene) -> None:  # type: ignore[no-untyped-def]
    data = screen(SETUP, scene.T_base_flange, scene.observations, scene.camera, None, 10)
    chosen = select_method(data, data.used, [])
    rms = {s.method.value: s.residuals.reprojection_rms_px for s in chosen.valid}  # type: ignore[union-attr]
    assert chosen.best.method.value == min(rms, key=rms.__getitem__)  # type: ignore[arg-type]
    assert chosen.selection.reason.startswith(f"lowest reprojection RMS of {len(chosen.valid)}")


def test_refine_or_keep_keeps_the_method_when_told_or_when_the_data_is_wrong(scene) -> None:  # type: ignore[no-untyped-def]
    data = screen(SETUP, scene.T_base_flange, scene.observations, scene.camera, None, 10)
    chosen = select_method(data, data.used, [])
    kw = {
        "robot_noise": RobotNoise(),
        "pixel_sigma_px": None,
        "loss": Loss.SOFT_L1,
        "pin_robot_noise": False,
        "intrinsics": IntrinsicsPrior(None, IntrinsicsSource.DERIVED),
    }
    kept = refine_or_keep(data, data.used, chosen, [], do_refine=False, **kw)  # type: ignore[arg-type]
    assert kept.summary is None and kept.selection == chosen.selection
    assert kept.X is chosen.best.X
    refined = refine_or_keep(data, data.used, chosen, [], do_refine=True, **kw)  # type: ignore[arg-type]
    assert refined.summary is not None and refined.holdout


def test_package_sorts_diagnostics_and_frames_x(scene) -> None:  # type: ignore[no-untyped-def]
    data = screen(SETUP, scene.T_base_flange, _weakened(scene), scene.camera, None, 10)
    inliers, rejected, diags = reject_outliers(data, None)
    chosen = select_method(data, inliers, diags)
    kw = {
        "robot_noise": RobotNoise(),
        "pixel_sigma_px": None,
        "loss": Loss.SOFT_L1,
        "pin_robot_noise": False,
        "intrinsics": IntrinsicsPrior(None, IntrinsicsSource.DERIVED),
    }
    kept = refine_or_keep(data, inliers, chosen, diags, do_refine=False, **kw)  # type: ignore[arg-type]
    res = package(data, "flange", chosen, kept, inliers, rejected)
    assert res.transform.name == "T_flange_cam" and res.target.name == "T_base_target"
    ranks = [{"error": 0, "warning": 1, "info": 2}[d.severity.value] for d in res.diagnostics]
    assert ranks == sorted(ranks) and any(d.severity is Severity.WARNING for d in res.diagnostics)
    whole = solve_hand_eye(
        SETUP, scene.T_base_flange, _weakened(scene), camera=scene.camera, do_refine=False
    )
    np.testing.assert_array_equal(whole.transform.matrix, res.transform.matrix)
