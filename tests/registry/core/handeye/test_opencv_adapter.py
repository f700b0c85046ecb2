"""Pin OpenCV's hand-eye naming against calwatch frames on noise-free synthetic data."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from registry.core.frames import T_from_R_t, inv_T
from registry.core.handeye.model import Setup, robot_side
from registry.core.handeye.opencv_adapter import Method, solve_ax_xb, solve_ax_xb_y
from registry.core.rotations import R_from_rotvec
from tests.registry.core.handeye.scenes import assert_close, make_scene


def _exact_scene(setup: Setup):  # type: ignore[no-untyped-def]
    sc = make_scene(
        np.random.default_rng(7),
        setup,
        12,
        pixel_sigma_px=0.0,
        robot_sigma_mm=0.0,
        robot_sigma_deg=0.0,
    )
    return sc, sc.B_true


def test_raw_calibrate_hand_eye_eye_in_hand_returns_T_flange_cam() -> None:
    sc, T_cam_target = _exact_scene(Setup.EYE_IN_HAND)
    T_base_flange = sc.T_base_flange_true
    R, t = cv2.calibrateHandEye(
        [T[:3, :3] for T in T_base_flange],  # R_gripper2base = our R_base_flange
        [T[:3, 3] for T in T_base_flange],
        [T[:3, :3] for T in T_cam_target],  # R_target2cam = our R_cam_target
        [T[:3, 3] for T in T_cam_target],
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    T_flange_cam = T_from_R_t(R, t)  # cam2gripper = our T_flange_cam
    assert_close(T_flange_cam, sc.X, 1e-3, 1e-4)
    assert np.linalg.norm(T_flange_cam[:3, 3] - inv_T(sc.X)[:3, 3]) > 0.01  # not the inverse


def test_raw_calibrate_hand_eye_eye_to_hand_takes_inverted_poses_returns_T_base_cam() -> None:
    sc, T_cam_target = _exact_scene(Setup.EYE_TO_HAND)
    T_flange_base = [inv_T(T) for T in sc.T_base_flange_true]
    R, t = cv2.calibrateHandEye(
        [T[:3, :3] for T in T_flange_base],
        [T[:3, 3] for T in T_flange_base],
        [T[:3, :3] for T in T_cam_target],
        [T[:3, 3] for T in T_cam_target],
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    assert_close(T_from_R_t(R, t), sc.X, 1e-3, 1e-4)  # sc.X is T_base_cam here


def test_raw_robot_world_naming_eye_in_hand() -> None:
    sc, T_cam_target = _exact_scene(Setup.EYE_IN_HAND)
    T_flange_base = [inv_T(T) for T in sc.T_base_flange_true]
    R_b2w, t_b2w, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(
        [T[:3, :3] for T in T_cam_target],  # world2cam = T_cam_target (world = board)
        [T[:3, 3].reshape(3, 1) for T in T_cam_target],
        [T[:3, :3] for T in T_flange_base],  # base2gripper = T_flange_base
        [T[:3, 3].reshape(3, 1) for T in T_flange_base],
        method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    )
    assert_close(T_from_R_t(R_g2c, t_g2c), inv_T(sc.X), 1e-3, 1e-4)  # T_cam_flange
    assert_close(T_from_R_t(R_b2w, t_b2w), inv_T(sc.Y), 1e-3, 1e-4)  # T_target_base


def test_robot_world_rejects_flat_translations() -> None:
    # PITFALLS: calibrateRobotWorldHandEye asserts on (3,) translations; the adapter passes (3, 1).
    sc, B = _exact_scene(Setup.EYE_IN_HAND)
    A = [inv_T(T) for T in sc.T_base_flange_true]
    with pytest.raises(cv2.error):
        cv2.calibrateRobotWorldHandEye(
            [T[:3, :3] for T in B],
            [T[:3, 3] for T in B],
            [T[:3, :3] for T in A],
            [T[:3, 3] for T in A],
        )


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("method", list(Method))
def test_adapter_recovers_X_and_Y_exactly(setup: Setup, method: Method) -> None:
    sc, B = _exact_scene(setup)
    A = robot_side(setup, sc.T_base_flange_true)
    if method.robot_world:
        X, Y = solve_ax_xb_y(A, B, method)
        assert_close(Y, sc.Y, 1e-3, 1e-3)
    else:
        X = solve_ax_xb(A, B, method)
    assert_close(X, sc.X, 1e-3, 1e-3)


def test_adapter_refuses_the_wrong_entry_point() -> None:
    A = np.repeat(np.eye(4)[None], 3, axis=0)
    with pytest.raises(ValueError, match="robot-world"):
        solve_ax_xb(A, A, Method.SHAH)
    with pytest.raises(ValueError, match="AX=XB"):
        solve_ax_xb_y(A, A, Method.TSAI)


rotvec = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)
offset = st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3)


@settings(max_examples=25, deadline=None)
@given(rotvec, offset, rotvec, offset, st.sampled_from(list(Setup)), st.integers(0, 2**31 - 1))
def test_adapter_recovers_any_X_from_exact_data(
    rx: list[float], tx: list[float], ry: list[float], ty: list[float], setup: Setup, seed: int
) -> None:
    X = T_from_R_t(R_from_rotvec(rx), tx)
    Y = T_from_R_t(R_from_rotvec(ry), ty)
    rng = np.random.default_rng(seed)
    B = np.array(
        [
            T_from_R_t(
                R_from_rotvec(rng.uniform(-1.0, 1.0, 3)),
                rng.uniform(-0.3, 0.3, 3) + np.array([0.0, 0.0, 1.0]),
            )
            for _ in range(8)
        ]
    )
    A = np.array([Y @ inv_T(b) @ inv_T(X) for b in B])
    T_base_flange = A if setup is Setup.EYE_IN_HAND else np.array([inv_T(a) for a in A])
    assert_close(solve_ax_xb(robot_side(setup, T_base_flange), B, Method.PARK), X, 1e-3, 1e-4)
