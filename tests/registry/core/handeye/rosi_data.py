"""Load ROS-Industrial's eye-to-hand ChArUco set with plain OpenCV 5 (detection in the test).

Board: 7 rows x 5 cols, 36.195 mm squares, 18.256 mm markers, DICT_6X6_250. An odd row count, so
the legacy-pattern flag makes no difference to the layout (it only matters for even row counts);
the loader checks that the corners it matches agree with the board's PnP either way.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from registry.core.frames import T_from_R_t
from registry.core.handeye.model import Camera, ViewObservation
from registry.core.rotations import R_from_q_xyzw

Array = NDArray[np.float64]
N_VIEWS = 16


@dataclass
class RosiSet:
    camera: Camera
    T_base_tool0: list[Array]
    observations: list[ViewObservation | None]
    n_corners: list[int]
    pnp_rms_px: list[float]


def make_board(legacy: bool = False) -> cv2.aruco.CharucoBoard:
    board = cv2.aruco.CharucoBoard(
        (5, 7), 0.036195, 0.018256, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    )
    board.setLegacyPattern(legacy)
    return board


def load(root: Path, legacy: bool = False, min_pnp_corners: int = 4) -> RosiSet:
    cal = yaml.safe_load((root / "cal_data.yaml").read_text())
    intr = cal["intrinsics"]
    K = np.array([[intr["fx"], 0, intr["cx"]], [0, intr["fy"], intr["cy"]], [0, 0, 1.0]])
    camera = Camera(K, np.zeros(5))
    board = make_board(legacy)
    detector = cv2.aruco.CharucoDetector(board)
    poses, observations, counts, rms = [], [], [], []
    for entry in cal["data"]:
        p = yaml.safe_load((root / entry["pose"]).read_text())
        q_xyzw = [p["qx"], p["qy"], p["qz"], p["qw"]]
        poses.append(T_from_R_t(R_from_q_xyzw(q_xyzw), [p["x"], p["y"], p["z"]]))
        image = cv2.imread(str(root / entry["image"]), cv2.IMREAD_GRAYSCALE)
        ch_corners, ch_ids, _, _ = detector.detectBoard(image)
        n = 0 if ch_ids is None else len(ch_ids)
        counts.append(n)
        if n < min_pnp_corners:
            observations.append(None)
            rms.append(float("nan"))
            continue
        obj, img = board.matchImagePoints(ch_corners, ch_ids)
        obj = obj.reshape(-1, 3).astype(np.float64)
        img = img.reshape(-1, 2).astype(np.float64)
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        assert ok
        uv, _ = cv2.projectPoints(obj, rvec, tvec, K, None)
        rms.append(float(np.sqrt(np.mean(np.sum((uv.reshape(-1, 2) - img) ** 2, axis=1)))))
        T = T_from_R_t(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
        observations.append(ViewObservation.make(T, img, obj))
    return RosiSet(camera, poses, observations, counts, rms)
