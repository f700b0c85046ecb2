"""Leave-one-view-out prediction and the selection it drives."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.handeye import RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.holdout import Holdout, _predict_view, holdout_refined
from registry.core.handeye.methods import run_methods
from registry.core.handeye.model import robot_side
from registry.core.handeye.projection import Corners, pack_corners
from registry.core.handeye.refine import Loss, estimate_view_sigmas, refine
from registry.core.handeye.select import SIGNIFICANT_T, choose
from tests.registry.core.handeye.scenes import make_scene


@pytest.mark.parametrize("loss", [Loss.SOFT_L1, Loss.LINEAR])
def test_one_step_leave_one_out_matches_a_full_re_solve(loss: Loss) -> None:
    # The held-out figures of the refinement come from one Gauss-Newton step without view i,
    # weighted by the robust loss at the solution; a full re-solve without the view is the
    # reference. (Unweighted, the step was up to 3x off with the default soft-L1 loss.)
    setup = Setup.EYE_IN_HAND
    sc = make_scene(
        np.random.default_rng(101),
        setup,
        12,
        robot_sigma_mm=0.5,
        robot_sigma_deg=0.1,
        rows=6,
        cols=5,
    )
    A = robot_side(setup, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    c = pack_corners(sc.observations)
    start = run_methods(A, B, sc.camera, c)[1]
    assert start.X is not None and start.Y is not None
    sig = estimate_view_sigmas(sc.camera, B, c)
    noise = RobotNoise(0.5, 0.1)
    ref = refine(setup, sc.T_base_flange, start.X, start.Y, sc.camera, c, noise, sig, loss)
    fast = holdout_refined(ref, A, B, c)
    full = []
    for i in range(4):
        keep = c.view != i
        ci = Corners(c.uv[keep], c.P_target[keep], c.view[keep], c.views[c.views != i])
        r = refine(setup, sc.T_base_flange, ref.X, ref.Y, sc.camera, ci, noise, sig[keep], loss)
        at = c.view == i
        sq, _, _ = _predict_view(A[i], B[i], r.X, r.Y, sc.camera, c.P_target[at], c.uv[at])
        assert fast.per_view_sq_px[i] == pytest.approx(sq, rel=0.06), i
        full.append(sq)
    assert np.sum(fast.per_view_sq_px[:4]) == pytest.approx(np.sum(full), rel=0.03)


def _h(name: str, per_view: list[float]) -> Holdout:
    return Holdout(name, float(np.sqrt(np.mean(per_view))), 1.0, 0.1, tuple(per_view))


def test_a_method_that_predicts_significantly_better_is_selected() -> None:
    refined = _h("refined", [4.0, 4.4, 3.9, 4.2, 4.1, 4.3])
    tsai = _h("tsai", [2.5, 2.6, 2.4, 2.8, 2.5, 2.7])
    park = _h("park", [3.0, 3.2, 2.9, 3.1, 3.0, 3.3])
    c = choose(refined, [park, tsai])
    assert c.name == "tsai" and c.best_method == "tsai" and not c.kept_worse
    assert "tsai predicts best" in c.reason and "paired t" in c.reason


def test_an_insignificant_difference_keeps_the_refined_x_and_says_why() -> None:
    refined = _h("refined", [2.0, 3.1, 1.9, 2.6, 2.4, 2.9])
    tsai = _h("tsai", [2.3, 2.7, 2.0, 2.5, 2.6, 2.6])
    c = choose(refined, [tsai])
    assert c.name == "refined" and c.kept_worse
    assert f"t >= {SIGNIFICANT_T:g}" in c.reason and "worse than tsai" in c.reason


def test_refined_predicting_best_is_selected_with_both_figures() -> None:
    c = choose(_h("refined", [1.0, 1.1]), [_h("park", [1.5, 1.6])])
    assert c.name == "refined" and not c.kept_worse
    assert "best method park" in c.reason


def test_the_selected_x_never_predicts_worse_without_a_reason() -> None:
    for seed, mm, deg in [(21, 0.05, 0.01), (22, 0.5, 0.1)]:
        sc = make_scene(
            np.random.default_rng(seed),
            Setup.EYE_TO_HAND,
            14,
            robot_sigma_mm=mm,
            robot_sigma_deg=deg,
            rows=6,
            cols=5,
        )
        res = solve_hand_eye(
            Setup.EYE_TO_HAND,
            sc.T_base_flange,
            sc.observations,
            camera=sc.camera,
            intrinsics_std=[0.0] * 9,
        )
        sel, best = res.holdout_of(res.selected.method), res.best_method_holdout
        assert sel is not None and best is not None
        assert len(res.holdout) == 1 + sum(m.transform is not None for m in res.methods)
        if sel.rms_px > best.rms_px:
            assert "within the noise" in res.selected.reason, res.selected.reason
        d = res.to_dict()["holdout"]
        assert d["selected"]["name"] == res.selected.method
        assert d["best_method"]["rms_px"] == best.rms_px
