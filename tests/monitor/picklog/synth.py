"""Synthetic cameras and picks for the pick-log tests (small frames: noise + shapes)."""

from __future__ import annotations

import cv2
import numpy as np

from monitor.picklog import Pick, PickCalibration, PickOutcome
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec

W, H = 320, 240
T0_NS = 1_765_000_000_000_000_000  # a fixed epoch time in ns (Dec 2025)


def calibration(serial: str = "cam0", eye_in_hand: bool = False) -> PickCalibration:
    K = np.array([[300.0, 0, W / 2], [0, 300.0, H / 2], [0, 0, 1]])
    if eye_in_hand:
        X = FramedTransform.from_R_t("flange", "cam", R_from_rotvec([0, 0, 0.1]), [0.0, 0.05, 0.1])
    else:
        X = FramedTransform.from_R_t("base", "cam", R_from_rotvec([np.pi, 0, 0]), [0.5, 0.0, 1.0])
    return PickCalibration(
        camera_serial=serial,
        camera=CameraModel(K, np.array([0.01, -0.02, 0.0, 0.0, 0.0]), (W, H)),
        hand_eye=X,
        versions={"intrinsics": 3, "hand-eye": 2, "grasp": 1},
        T_obj_grasp=FramedTransform.from_R_t("obj", "grasp", np.eye(3), [0.0, 0.0, 0.02]),
        lens="kowa-lm8hc-f4",
    )


def frame(rng: np.random.Generator, w: int = W, h: int = H) -> np.ndarray:
    img = rng.integers(0, 40, size=(h, w), dtype=np.uint8)
    cx, cy = int(rng.integers(40, w - 40)), int(rng.integers(40, h - 40))
    cv2.circle(img, (cx, cy), 30, 220, -1)
    cv2.rectangle(img, (10, 10), (60, 50), 150, -1)
    return img


def pick(
    i: int,
    rng: np.random.Generator,
    serial: str = "cam0",
    with_frame: bool = True,
    eye_in_hand: bool = False,
    t0_ns: int = T0_NS,
) -> Pick:
    T_cam_obj = FramedTransform.from_R_t(
        "cam", "obj", R_from_rotvec(rng.normal(0, 0.1, 3)), [rng.normal(0, 0.05), 0.0, 0.6]
    )
    P_obj = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0]], dtype=float)
    uv = rng.uniform(0, 200, size=(4, 2))
    T_base_flange = (
        FramedTransform.from_R_t("base", "flange", np.eye(3), [0.4, 0.1, 0.6])
        if eye_in_hand
        else None
    )
    return Pick(
        pick_id=f"p{i:06d}",
        time_ns=t0_ns + i * 10_000_000,
        camera_serial=serial,
        T_cam_obj=T_cam_obj,
        frame=frame(rng) if with_frame else None,
        uv_px=uv,
        P_obj=P_obj,
        inliers=4,
        reprojection_rms_px=0.3,
        outcome=PickOutcome.SUCCESS if i % 5 else PickOutcome.MISS,
        T_base_flange=T_base_flange,
        application={"part": "bracket", "n": i},
    )
