"""Generated datasets calibrate back to their ground truth with plain OpenCV calls."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from monitor.sim.dataset import (
    HandEyeOptions,
    generate_hand_eye_dataset,
    generate_intrinsics_dataset,
)
from monitor.sim.presets import camera_preset
from registry.core.detect import detect_target
from registry.core.mount import Setup
from registry.core.poses import PoseFormat, Units
from registry.core.rotations import rotvec_from_R
from registry.core.targets import parse_target_spec
from registry.io.poses import read_pose_file

SPEC = parse_target_spec("charuco:6x8:0.025:0.018:DICT_5X5_250")


def grey(path: Path) -> np.ndarray:
    return np.asarray(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))


def test_intrinsics_dataset_recovers_focal(tmp_path: Path) -> None:
    info = camera_preset("webcam-640")
    generate_intrinsics_dataset(tmp_path / "d", info, SPEC, 12, seed=11)
    gt = json.loads((tmp_path / "d" / "ground_truth.json").read_text())
    obj, img = [], []
    for v in gt["views"]:
        det = detect_target(grey(tmp_path / "d" / v["image"]), SPEC)
        assert not det.weak
        obj.append(det.object_points.astype(np.float32))
        img.append(det.image_points.astype(np.float32))
    rms, K, *_ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    assert rms < 0.12  # noise and blur on
    Kt = np.array(gt["camera"]["K"])
    assert abs(K[0, 0] / Kt[0, 0] - 1) < 1e-3 and abs(K[1, 1] / Kt[1, 1] - 1) < 1e-3
    assert np.abs(K[:2, 2] - Kt[:2, 2]).max() < 2.5  # 12 views: the principal point is loose


def test_hand_eye_dataset_recovers_X(tmp_path: Path) -> None:
    info = camera_preset("webcam-640")
    opts = HandEyeOptions(Setup.EYE_IN_HAND, 10, PoseFormat.from_name("abb"), Units.MM, 0.05, 0.01)
    generate_hand_eye_dataset(tmp_path / "d", info, SPEC, opts, seed=12)
    gt = json.loads((tmp_path / "d" / "ground_truth.json").read_text())
    cam = info.intrinsics
    poses = read_pose_file(tmp_path / "d" / "poses.csv", PoseFormat.from_name("abb"), "mm")
    Rg, tg, Rt, tt = [], [], [], []
    for T, v in zip(poses, gt["views"], strict=True):
        det = detect_target(grey(tmp_path / "d" / v["image"]), SPEC)
        ok, rvec, tvec = cv2.solvePnP(det.object_points, det.image_points, cam.K, cam.dist)
        assert ok
        Rg.append(T[:3, :3])
        tg.append(T[:3, 3:])
        Rt.append(cv2.Rodrigues(rvec)[0])
        tt.append(tvec)
    R, t = cv2.calibrateHandEye(Rg, tg, Rt, tt, method=cv2.CALIB_HAND_EYE_PARK)
    X = np.array(gt["X"]["matrix"])
    assert np.linalg.norm(t.ravel() - X[:3, 3]) < 1.5e-3
    assert np.degrees(np.linalg.norm(rotvec_from_R(R.T @ X[:3, :3]))) < 0.1
