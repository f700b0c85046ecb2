"""replay_pick and solve_pnp against matrix products written out here and exact projections."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from monitor.picklog.calibration import PickCalibration
from monitor.picklog.messages import pick_messages, resolve_pick
from monitor.picklog.record import PickRecord
from monitor.review import replay_pick, solve_pnp
from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput
from tests.monitor.picklog import synth


def _record(eye_in_hand: bool, with_model: bool = True) -> PickRecord:
    rng = np.random.default_rng(2)
    pick = synth.pick(1, rng, eye_in_hand=eye_in_hand, with_frame=False)
    if not with_model:
        import dataclasses

        pick = dataclasses.replace(pick, P_obj=None)
    cal: PickCalibration = synth.calibration(eye_in_hand=eye_in_hand)
    (_, data), *_ = pick_messages(resolve_pick(pick, cal), None)
    return PickRecord.model_validate_json(data)


def test_eye_in_hand_old_X_by_hand() -> None:
    rec = _record(eye_in_hand=True)
    X_old = FramedTransform.from_R_t(
        "flange", "cam", R_from_rotvec([0, 0.01, 0.1]), [0, 0.052, 0.1]
    )
    r = replay_pick(rec, X=X_old)
    assert rec.T_base_flange is not None and rec.T_base_grasp is not None
    A = rec.T_base_flange.matrix @ X_old.matrix @ rec.T_cam_obj.matrix
    np.testing.assert_allclose(r.T_base_obj.matrix, A, atol=1e-12)
    G_rec = rec.T_base_grasp.matrix
    G = A @ np.linalg.inv(rec.T_base_obj.matrix) @ G_rec
    assert r.T_base_grasp is not None
    np.testing.assert_allclose(r.T_base_grasp.matrix, G, atol=1e-12)
    assert r.grasp_shift_mm == pytest.approx(np.linalg.norm(G[:3, 3] - G_rec[:3, 3]) * 1e3)
    # X_old turns the camera 0.01 rad about y more than the recorded X: the object turns by that
    assert r.obj_rotation_deg == pytest.approx(math.degrees(0.01), rel=1e-3)


def test_eye_in_hand_X_needs_the_robot_pose_and_frames_are_checked() -> None:
    rec = _record(eye_in_hand=False)
    X = FramedTransform.from_R_t("flange", "cam", np.eye(3), [0, 0, 0.1])
    with pytest.raises(InvalidInput, match="no robot pose T_base_flange"):
        replay_pick(rec, X=X)
    with pytest.raises(InvalidInput, match="T_base_cam or T_flange_cam"):
        replay_pick(rec, X=FramedTransform.from_R_t("base", "tcp", np.eye(3), [0, 0, 0]))
    nomodel = _record(eye_in_hand=False, with_model=False)
    K = synth.calibration().camera.K
    with pytest.raises(InvalidInput, match="no model points"):
        replay_pick(nomodel, intrinsics=CameraModel(K, np.zeros(5), (640, 480)))


@pytest.mark.parametrize("fisheye", [False, True])
def test_solve_pnp_recovers_the_pose_exactly(fisheye: bool) -> None:
    K = np.array([[800.0, 0, 320], [0, 805.0, 240], [0, 0, 1]])
    D = (
        np.array([-0.05, 0.01, 0.002, -0.001])
        if fisheye
        else np.array([-0.2, 0.05, 1e-3, -1e-3, 0.0])
    )
    P = np.array(
        [[-0.03, -0.02, 0], [0.03, -0.02, 0], [0.03, 0.02, 0], [-0.03, 0.02, 0], [0, 0, 0.01]]
    )
    truth = FramedTransform.from_R_t(
        "cam", "obj", R_from_rotvec([0.2, -0.1, 0.3]), [0.02, -0.01, 0.5]
    )
    rvec, _ = cv2.Rodrigues(truth.R)
    if fisheye:
        uv, _ = cv2.fisheye.projectPoints(P.reshape(-1, 1, 3), rvec, truth.t, K, D)
    else:
        uv, _ = cv2.projectPoints(P, rvec, truth.t, K, D)
    guess = FramedTransform.from_R_t(
        "cam", "obj", R_from_rotvec([0.25, -0.1, 0.3]), [0.02, 0, 0.52]
    )
    lens = CameraModel(K, D, (640, 480), DistortionModel.FISHEYE if fisheye else None)
    T, rms = solve_pnp(uv.reshape(-1, 2), P, lens, guess)
    d_m, d_rad = T.distance_to(truth)
    assert d_m < 1e-7 and d_rad < 1e-6 and rms < 1e-4
    with pytest.raises(InvalidInput, match=">= 4 keypoints"):
        solve_pnp(uv.reshape(-1, 2)[:3], P[:3], lens, guess)
