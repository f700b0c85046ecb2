"""Load Jin et al.'s real eye-in-hand ChArUco set (GitHub MatthewJin001/3Ddata, folder
``eyeinhand_rs_pattern``): Jaka Zu7 arm, RealSense D415 on the flange, 1280x720 px.

The layout, as the authors' MATLAB (MatthewJin001/Single3D, ``preprocess2D.m``,
``eular2dcm.m``) reads it:

- ``robot/tcp.txt``: one line per capture, ``x y z roll pitch yaw`` (mm, rad), the pose of the
  tool in the base frame (``T_base_tool``, the robot side of AX=ZB as given), rotation
  ``Rz(yaw) Ry(pitch) Rx(roll)``, that is calwatch's ``xyz-euler-xyz-extrinsic-rad`` (read here
  with calwatch's own pose reader, ``--units mm``). Line ``N`` (1-based) is capture ``N``.
- ``pointUndistort/N_undistort.txt``: capture ``N``'s 24 ChArUco corners, two lines per corner:
  ``id X Y Z`` (the corner in the camera frame, mm, from the depth camera) then ``id u v 0`` (its
  pixel in the undistorted colour image). Captures whose board was not found have no file.
- The board: 6 x 4 inner corners, 30 mm squares; corner ``id`` at ``(30 (id % 6), 30 (id // 6),
  0)`` mm (the authors' ``pattern_T``).

The pixels are undistorted, so the camera is a pinhole without distortion; its ``K`` is fitted
from the (X, Y, Z) -> (u, v) pairs, which the dataset's pixels are exact projections of (RMS
~1e-5 px). Nothing of the data is in this repository: the benchmark reads a checkout of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.poses import PoseFormat
from registry.io.poses import read_pose_file

Array = NDArray[np.float64]
IMAGE_SIZE = (1280, 720)
POSE_FORMAT = "xyz-euler-xyz-extrinsic-rad"
COLS, ROWS, PITCH_M = 6, 4, 0.030
N_CORNERS = COLS * ROWS


@dataclass
class JinSet:
    captures: list[int]  # 1-based capture numbers, one per view
    T_base_tool: list[Array]  # (4, 4), metres
    uv: list[Array]  # (24, 2) px, undistorted image
    P_cam_mm: list[Array]  # (24, 3) mm, the depth camera's corners
    board: Array  # (24, 3) m, target frame
    camera: CameraModel
    fit_rms_px: float  # of K over every view's (X, Y, Z) -> (u, v)


def board_points() -> Array:
    ids = np.arange(N_CORNERS)
    return np.asarray(
        np.c_[ids % COLS, ids // COLS, np.zeros(N_CORNERS)] * PITCH_M, dtype=np.float64
    )


def read_corners(path: Path) -> tuple[Array, Array]:
    """``(uv (24, 2) px, P_cam (24, 3) mm)`` of one ``N_undistort.txt``, ids 0..23 in order."""
    a = np.loadtxt(path, ndmin=2)
    if a.shape != (2 * N_CORNERS, 4):
        raise SystemExit(f"{path}: {a.shape[0]} lines of {a.shape[1]} numbers, expected 48 of 4")
    ids_3d, ids_2d = a[0::2, 0], a[1::2, 0]
    if not (np.array_equal(ids_3d, np.arange(N_CORNERS)) and np.array_equal(ids_2d, ids_3d)):
        raise SystemExit(f"{path}: corner ids are not 0..23, each as a 3D then a 2D line")
    if np.any(a[1::2, 3] != 0):
        raise SystemExit(f"{path}: a pixel line (the second of a corner's two) does not end in 0")
    return a[1::2, 1:3], a[0::2, 1:4]


def fit_K(uv: Sequence[Array], P_mm: Sequence[Array]) -> tuple[Array, float]:
    """Pinhole ``K`` (no skew) by least squares on ``u = fx X/Z + cx``, ``v = fy Y/Z + cy``."""
    U, P = np.vstack(uv), np.vstack(P_mm)
    K = np.eye(3)
    res = []
    for axis in (0, 1):
        A = np.c_[P[:, axis] / P[:, 2], np.ones(len(P))]
        (f, c), *_ = np.linalg.lstsq(A, U[:, axis], rcond=None)
        K[axis, axis], K[axis, 2] = f, c
        res.append(A @ (f, c) - U[:, axis])
    return K, float(np.sqrt(np.mean(np.sum(np.square(res), axis=0))))


def load(root: Path, captures: Sequence[int] | None = None) -> JinSet:
    """The views of ``root`` (an ``eyeinhand_rs_pattern`` folder): ``captures`` (1-based), or
    every capture with a corner file."""
    poses = read_pose_file(root / "robot" / "tcp.txt", PoseFormat.from_name(POSE_FORMAT), "mm")
    files = {
        int(p.name.split("_")[0]): p for p in (root / "pointUndistort").glob("*_undistort.txt")
    }
    chosen = sorted(files) if captures is None else list(captures)
    missing = [n for n in chosen if n not in files]
    if missing or not chosen:
        raise SystemExit(f"{root}/pointUndistort has no file for capture(s) {missing or 'any'}")
    beyond = [n for n in chosen if not 1 <= n <= len(poses)]
    if beyond:
        raise SystemExit(f"captures {beyond} have no line in tcp.txt ({len(poses)} lines)")
    corners = [read_corners(files[n]) for n in chosen]
    uv = [c[0] for c in corners]
    P_mm = [c[1] for c in corners]
    K, rms = fit_K(uv, P_mm)
    return JinSet(
        chosen,
        [poses[n - 1] for n in chosen],
        uv,
        P_mm,
        board_points(),
        CameraModel(K, np.zeros(5), IMAGE_SIZE),
        rms,
    )
