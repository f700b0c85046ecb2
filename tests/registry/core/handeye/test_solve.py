"""The solve_hand_eye contract: frames, result shape, selection, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from registry.core import handeye
from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform
from registry.core.handeye import Code, RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.model import ViewObservation
from registry.core.handeye.observe import observation_from_corners
from registry.errors import CalibrationError, InvalidInput, InvalidTransform
from tests.registry.core.handeye.scenes import make_scene

NOISE = RobotNoise(0.05, 0.01)


def test_all_is_curated() -> None:
    for name in handeye.__all__:
        assert hasattr(handeye, name), name
    assert "solve_hand_eye" in handeye.__all__


@pytest.mark.parametrize(
    ("setup", "x_frames", "y_frames"),
    [
        (Setup.EYE_IN_HAND, ("flange", "cam"), ("base", "target")),
        (Setup.EYE_TO_HAND, ("base", "cam"), ("flange", "target")),
    ],
)
def test_result_frames_and_json(
    setup: Setup, x_frames: tuple[str, str], y_frames: tuple[str, str]
) -> None:
    sc = make_scene(np.random.default_rng(21), setup, 12, robot_sigma_mm=0.05, robot_sigma_deg=0.01)
    poses = [FramedTransform("base", "flange", T) for T in sc.T_base_flange]
    res = solve_hand_eye(setup, poses, sc.observations, camera=sc.camera, robot_noise=NOISE)
    assert (res.transform.parent, res.transform.child) == x_frames
    assert (res.target.parent, res.target.child) == y_frames
    assert res.transform.distance_to(FramedTransform(*x_frames, sc.X))[0] < 1e-3
    assert res.target.distance_to(FramedTransform(*y_frames, sc.Y))[0] < 1e-3
    for m in res.methods:
        assert m.transform is not None and (m.transform.parent, m.transform.child) == x_frames
    data = json.loads(json.dumps(res.to_dict()))
    assert set(data) >= {
        "transform",
        "residuals",
        "methods",
        "selected",
        "rejected_samples",
        "diagnostics",
    }
    assert [m["method"] for m in data["methods"]] == [
        "tsai",
        "park",
        "horaud",
        "andreff",
        "daniilidis",
        "shah",
        "li",
    ]
    assert data["selected"]["method"] == "refined" and "px" in data["selected"]["reason"]
    assert data["residuals"]["reprojection_rms_px"] < 0.5
    assert data["refinement"]["success"] is True
    assert (
        data["rotation_diversity"]["ratio"] > 0.1 and data["rotation_diversity"]["range_deg"] > 30
    )
    assert len(data["method_spread"]["per_method"]) == 7
    assert res.ok
    res.raise_on_errors()  # no error-level diagnostics: does not raise


def test_tcp_poses_name_X_by_their_child_frame() -> None:
    sc = make_scene(np.random.default_rng(22), Setup.EYE_IN_HAND, 10)
    poses = [FramedTransform("base", "tcp", T) for T in sc.T_base_flange]
    res = solve_hand_eye(Setup.EYE_IN_HAND, poses, sc.observations, camera=sc.camera)
    assert res.transform.name == "T_tcp_cam"


def test_without_pixels_selection_uses_consistency_and_no_refinement() -> None:
    sc = make_scene(np.random.default_rng(23), Setup.EYE_TO_HAND, 12)
    obs = [ViewObservation.make(o.T_cam_target) for o in sc.observations]
    res = solve_hand_eye(Setup.EYE_TO_HAND, sc.T_base_flange, obs)
    assert res.selected.method in {m.value for m in handeye.Method}
    assert "consistency" in res.selected.reason
    assert res.refinement is None and res.residuals.reprojection_rms_px is None


def test_error_diagnostics_are_impossible_to_miss() -> None:
    sc = make_scene(np.random.default_rng(24), Setup.EYE_IN_HAND, 12, motion="single-axis")
    res = solve_hand_eye(Setup.EYE_IN_HAND, sc.T_base_flange, sc.observations, camera=sc.camera)
    assert not res.ok and res.errors[0].code is Code.ROTATION_DIVERSITY_LOW
    assert res.diagnostics[0].severity is handeye.Severity.ERROR  # errors sort first
    assert "not refined" in res.selected.reason
    with pytest.raises(CalibrationError, match=r"\[rotation-diversity-low\]"):
        res.raise_on_errors()


def test_failed_methods_are_never_selected() -> None:
    sc = make_scene(np.random.default_rng(25), Setup.EYE_IN_HAND, 12, motion="translation-only")
    res = solve_hand_eye(Setup.EYE_IN_HAND, sc.T_base_flange, sc.observations, camera=sc.camera)
    failed = {m.method for m in res.methods if m.failure is not None}
    assert failed
    assert res.selected.method not in failed
    for m in res.methods:
        assert (m.transform is None) == (m.failure is not None)


def test_bad_input_is_named() -> None:
    sc = make_scene(np.random.default_rng(26), Setup.EYE_IN_HAND, 6)
    poses, obs = sc.T_base_flange, sc.observations
    with pytest.raises(InvalidInput, match="6 robot poses but 5 observations"):
        solve_hand_eye(Setup.EYE_IN_HAND, poses, obs[:5], camera=sc.camera)
    bad = poses.copy()
    bad[2, 0, 0] = 2.0
    with pytest.raises(InvalidTransform, match="robot pose 2"):
        solve_hand_eye(Setup.EYE_IN_HAND, bad, obs, camera=sc.camera)
    with pytest.raises(InvalidInput, match="expected T_base_flange"):
        solve_hand_eye(
            Setup.EYE_IN_HAND,
            [FramedTransform("flange", "base", T) for T in poses],
            obs,
            camera=sc.camera,
        )
    with pytest.raises(InvalidInput, match="without a camera"):
        solve_hand_eye(Setup.EYE_IN_HAND, poses, obs)
    with pytest.raises(InvalidInput, match="expected a Setup"):
        solve_hand_eye("eye-in-hand", poses, obs, camera=sc.camera)  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="alternative 'x' has 2 poses, expected 6"):
        solve_hand_eye(
            Setup.EYE_IN_HAND, poses, obs, camera=sc.camera, alternatives={"x": poses[:2]}
        )
    with pytest.raises(CalibrationError, match="only 2 usable views of 6"):
        solve_hand_eye(
            Setup.EYE_IN_HAND, poses, [obs[0], obs[1], None, None, None, None], camera=sc.camera
        )
    with pytest.raises(InvalidInput, match="sigma_mm"):
        RobotNoise(-1.0, 0.1)


def test_fisheye_camera_model_is_handled_by_undistorting_the_corners() -> None:
    rng = np.random.default_rng(31)
    sc = make_scene(
        rng, Setup.EYE_TO_HAND, 12, pixel_sigma_px=0.0, robot_sigma_mm=0.05, robot_sigma_deg=0.01
    )
    cam = CameraModel(
        sc.camera.K, np.array([0.05, -0.02, 0.004, -0.001]), (1600, 1200), DistortionModel.FISHEYE
    )
    obs = []
    for o, B in zip(sc.observations, sc.B_true, strict=True):
        assert o.P_target is not None
        uv = cam.project(o.P_target @ B[:3, :3].T + B[:3, 3]) + rng.normal(0, 0.15, (48, 2))
        obs.append(ViewObservation.make(o.T_cam_target, uv, o.P_target))
    res = solve_hand_eye(Setup.EYE_TO_HAND, sc.T_base_flange, obs, camera=cam, robot_noise=NOISE)
    assert res.ok and res.selected.method == "refined"
    assert res.residuals.reprojection_rms_px is not None and res.residuals.reprojection_rms_px < 0.5
    assert res.transform.distance_to(FramedTransform("base", "cam", sc.X))[0] < 1e-3


def test_small_targets_are_not_all_weak() -> None:
    # A 2x2-corner target (like one marker's 4 corners) must not make every view "weak".
    sc = make_scene(
        np.random.default_rng(32),
        Setup.EYE_IN_HAND,
        12,
        rows=2,
        cols=2,
        square_m=0.1,
        robot_sigma_mm=0.05,
        robot_sigma_deg=0.01,
    )
    res = solve_hand_eye(
        Setup.EYE_IN_HAND, sc.T_base_flange, sc.observations, camera=sc.camera, robot_noise=NOISE
    )
    assert Code.WEAK_VIEW not in res.codes()
    assert len(res.views_used) == 12


def test_observation_from_corners_recovers_the_pose() -> None:
    sc = make_scene(np.random.default_rng(33), Setup.EYE_IN_HAND, 3, pixel_sigma_px=0.0)
    cam = CameraModel(sc.camera.K, sc.camera.dist[:5], (1600, 1200))
    o = sc.observations[0]
    assert o.uv is not None and o.P_target is not None
    obs = observation_from_corners(o.uv, o.P_target, cam)
    assert obs is not None
    T = FramedTransform("cam", "target", obs.T_cam_target)
    d_m, d_rad = T.distance_to(FramedTransform("cam", "target", sc.B_true[0]))
    assert d_m < 1e-6 and d_rad < 1e-6
    assert observation_from_corners(o.uv[:3], o.P_target[:3], cam) is None
    with pytest.raises(InvalidInput, match="5 image points but 4 object points"):
        observation_from_corners(o.uv[:5], o.P_target[:4], cam)
