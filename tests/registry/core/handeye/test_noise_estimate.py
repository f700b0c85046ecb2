"""Noise levels estimated from the data (variance components) and what happens when the data
cannot separate them."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.handeye import Code, RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.methods import run_methods
from registry.core.handeye.model import robot_side
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.refine import estimate_view_sigmas
from registry.core.handeye.variance import MIN_REDUNDANCY, estimate_noise
from tests.registry.core.handeye.scenes import Scene, make_scene


def _estimate(sc: Scene, stated: RobotNoise, pin: bool = False):  # type: ignore[no-untyped-def]
    A = robot_side(sc.setup, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    corners = pack_corners(sc.observations)
    start = run_methods(A, B, sc.camera, corners)[1]
    assert start.X is not None and start.Y is not None
    sig = estimate_view_sigmas(sc.camera, B, corners)
    return estimate_noise(
        sc.setup,
        sc.T_base_flange,
        start.X,
        start.Y,
        sc.camera,
        corners,
        stated,
        sig,
        pin_robot_noise=pin,
    )


@pytest.mark.parametrize(
    ("setup", "mm", "deg", "stated"),
    [
        (Setup.EYE_IN_HAND, 0.5, 0.1, RobotNoise(0.01, 0.002)),
        (Setup.EYE_TO_HAND, 0.1, 0.02, RobotNoise(0.005, 0.001)),
        (Setup.EYE_IN_HAND, 0.1, 0.02, RobotNoise(2.0, 0.4)),
    ],
)
def test_robot_noise_is_recovered_whatever_was_stated(
    setup: Setup, mm: float, deg: float, stated: RobotNoise
) -> None:
    # 20 poses with 0.15 px corners: the robot's noise is well separated from the corners'.
    # Stated 20-50x too low or 20x too high, the estimate lands near the truth.
    sc = make_scene(
        np.random.default_rng(11), setup, 20, robot_sigma_mm=mm, robot_sigma_deg=deg, rows=6, cols=5
    )
    _, est = _estimate(sc, stated)
    rot, trans = est.component("robot_rotation"), est.component("robot_translation")
    corners = est.component("corners")
    assert est.converged
    assert rot.separable and trans.separable
    # One seed: a component with redundancy r scatters by ~1 / sqrt(2 r) (15 % at r = 20).
    assert 0.6 < rot.estimated / deg < 1.6, rot
    assert 0.6 < trans.estimated / mm < 1.6, trans
    assert 0.8 < corners.estimated / 0.15 < 1.25, corners
    for c in (rot, trans):  # widened by the Student-t factor of its redundancy
        assert c.used == pytest.approx(c.estimated * np.sqrt(c.redundancy / (c.redundancy - 2)))


def test_pinned_noise_is_used_as_stated() -> None:
    sc = make_scene(
        np.random.default_rng(12),
        Setup.EYE_IN_HAND,
        20,
        robot_sigma_mm=0.5,
        robot_sigma_deg=0.1,
        rows=6,
        cols=5,
    )
    ref, est = _estimate(sc, RobotNoise(0.1, 0.02), pin=True)
    assert est.robot_noise == RobotNoise(0.1, 0.02)
    assert ref.noise == RobotNoise(0.1, 0.02)
    assert all(c.pinned for c in est.components if c.name != "corners")


def test_inseparable_noise_widens_never_narrows() -> None:
    # 5 poses: 15 rows per robot component, most absorbed by X, Y and the poses' own freedom.
    # The estimate is not trusted; the larger of stated and estimated is used, with a warning.
    sc = make_scene(
        np.random.default_rng(13),
        Setup.EYE_IN_HAND,
        5,
        robot_sigma_mm=0.05,
        robot_sigma_deg=0.01,
        pixel_sigma_px=0.5,
        rows=6,
        cols=5,
    )
    stated = RobotNoise(0.3, 0.06)
    _, est = _estimate(sc, stated)
    weak = [c for c in est.components if c.name != "corners" and c.redundancy < MIN_REDUNDANCY]
    assert weak, est.components
    for c in weak:
        assert not c.separable and c.used == max(c.stated, c.estimated) >= c.stated
    res = solve_hand_eye(
        Setup.EYE_IN_HAND,
        sc.T_base_flange,
        sc.observations,
        camera=sc.camera,
        robot_noise=stated,
        intrinsics_std=[0.0] * 9,
    )
    assert Code.NOISE_NOT_SEPARABLE in res.codes()


def test_default_options_report_what_was_found() -> None:
    sc = make_scene(
        np.random.default_rng(14),
        Setup.EYE_TO_HAND,
        20,
        robot_sigma_mm=0.5,
        robot_sigma_deg=0.1,
        rows=6,
        cols=5,
    )
    res = solve_hand_eye(Setup.EYE_TO_HAND, sc.T_base_flange, sc.observations, camera=sc.camera)
    assert res.refinement is not None
    d = res.to_dict()["refinement"]
    assert d["robot_noise_mm"]["stated"] == 0.1 and d["robot_noise_deg"]["stated"] == 0.02
    assert 0.35 < d["robot_noise_mm"]["estimated"] < 0.7
    assert 0.07 < d["robot_noise_deg"]["estimated"] < 0.14
    assert 1.0 < d["robot_noise_mm"]["used"] / d["robot_noise_mm"]["estimated"] < 1.1
    assert Code.ROBOT_NOISE_UNDERSTATED in res.codes()
