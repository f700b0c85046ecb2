"""Hand-eye on datasets written by the virtual cell (rendered images, a KUKA pose file).

The sim's generator renders the views and writes the poses as a controller reports them; here
they are read back through registry.io.poses, detected by registry.core.detect, and solved.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from monitor.sim.dataset import HandEyeOptions, generate_hand_eye_dataset
from monitor.sim.presets import camera_preset
from monitor.sim.robot import Degenerate
from registry.core.detect import detect_target
from registry.core.frames import FramedTransform
from registry.core.handeye import (
    Code,
    HandEyeResult,
    RobotNoise,
    Setup,
    Severity,
    observation_from_corners,
    solve_hand_eye,
)
from registry.core.poses import PoseFormat, Units
from registry.core.targets import parse_target_spec
from registry.io.poses import read_pose_file

TARGET = "charuco:7x5:0.03:0.022:DICT_5X5_100"
KUKA = PoseFormat.from_name("kuka")


def _solve_dataset(out: Path, noise: RobotNoise) -> tuple[HandEyeResult, dict[str, Any]]:
    truth = json.loads((out / "ground_truth.json").read_text())
    cam = camera_preset("webcam-640").intrinsics
    spec = parse_target_spec(truth["target"])
    observations = []
    for view in truth["views"]:
        det = detect_target(cv2.imread(str(out / view["image"]), cv2.IMREAD_GRAYSCALE), spec)
        observations.append(observation_from_corners(det.image_points, det.object_points, cam))
    poses = read_pose_file(out / truth["poses_file"], KUKA, Units.MM)
    res = solve_hand_eye(Setup(truth["setup"]), poses, observations, camera=cam, robot_noise=noise)
    return res, truth


@pytest.mark.slow
def test_stale_pose_in_a_rendered_kuka_dataset_is_found(tmp_path: Path) -> None:
    info = camera_preset("webcam-640", mount=Setup.EYE_TO_HAND)
    opts = HandEyeOptions(
        Setup.EYE_TO_HAND,
        12,
        KUKA,
        Units.MM,
        robot_noise_mm=0.2,
        robot_noise_deg=0.05,
        outliers=1,
    )
    generate_hand_eye_dataset(tmp_path / "ds", info, parse_target_spec(TARGET), opts, seed=4)
    res, truth = _solve_dataset(tmp_path / "ds", RobotNoise(0.2, 0.05))
    assert [r.index for r in res.rejected_samples] == truth["outliers"]
    assert Code.SAMPLE_OUTLIER in res.codes() and res.ok
    d_m, d_rad = res.transform.distance_to(FramedTransform.from_dict(truth["X"]))
    assert d_m < 2e-3 and np.degrees(d_rad) < 0.2


@pytest.mark.slow
def test_single_axis_rendered_dataset_is_refused(tmp_path: Path) -> None:
    info = camera_preset("webcam-640", mount=Setup.EYE_IN_HAND)
    opts = HandEyeOptions(
        Setup.EYE_IN_HAND,
        8,
        KUKA,
        Units.MM,
        robot_noise_mm=0.1,
        robot_noise_deg=0.02,
        degenerate=Degenerate.SINGLE_AXIS,
    )
    generate_hand_eye_dataset(tmp_path / "ds", info, parse_target_spec(TARGET), opts, seed=5)
    res, _ = _solve_dataset(tmp_path / "ds", RobotNoise(0.1, 0.02))
    diversity = [d for d in res.diagnostics if d.code is Code.ROTATION_DIVERSITY_LOW]
    assert diversity and diversity[0].severity is Severity.ERROR and not res.ok
