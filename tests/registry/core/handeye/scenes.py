"""Synthetic hand-eye scenes with ground truth, without the renderer.

A board of ``rows x cols`` corners is placed in front of the camera at each view (``B_i =
T_cam_target_i``), the true robot poses follow from ``A_i = Y @ B_i^-1 @ X^-1``; corners are
projected with ``cv2.projectPoints`` plus pixel noise, PnP gives the observed ``T_cam_target``,
and the reported robot poses carry per-axis Gaussian noise in the flange frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.frames import T_from_R_t, inv_T
from registry.core.handeye.model import Camera, Setup, ViewObservation
from registry.core.rotations import R_from_rotvec

Array = NDArray[np.float64]

K_DEFAULT = np.array([[1400.0, 0.0, 800.0], [0.0, 1400.0, 600.0], [0.0, 0.0, 1.0]])
DIST_DEFAULT = np.array([-0.08, 0.05, 0.0005, -0.0003, 0.0])
IMAGE_SIZE = (1600, 1200)


@dataclass
class Scene:
    setup: Setup
    X: Array  # true X (4, 4)
    Y: Array  # true fixed target pose (4, 4)
    T_base_flange_true: Array  # (N, 4, 4)
    T_base_flange: Array  # (N, 4, 4) as reported by the robot (noisy)
    observations: list[ViewObservation]
    camera: Camera
    B_true: Array  # (N, 4, 4) true T_cam_target


def board_points(rows: int = 8, cols: int = 6, square_m: float = 0.03) -> Array:
    grid = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2).astype(np.float64) * square_m
    return np.hstack([grid, np.zeros((len(grid), 1))])


def true_transforms(setup: Setup) -> tuple[Array, Array]:
    if setup is Setup.EYE_IN_HAND:
        X = T_from_R_t(R_from_rotvec([0.05, -0.1, 1.6]), [0.045, -0.032, 0.085])
        Y = T_from_R_t(R_from_rotvec([np.pi, 0.0, 0.3]), [0.62, 0.11, 0.02])
    else:
        X = T_from_R_t(R_from_rotvec([2.2, -1.9, 0.35]), [1.05, 0.22, 1.25])
        Y = T_from_R_t(R_from_rotvec([0.3, 0.2, -0.4]), [0.01, 0.06, 0.13])
    return X, Y


def _view_rotation(rng: np.random.Generator, motion: str, max_tilt_deg: float) -> Array:
    if motion == "full":
        axis = rng.normal(size=2)
        axis /= np.linalg.norm(axis)
        tilt = np.radians(rng.uniform(10.0, max_tilt_deg))
        roll = np.radians(rng.uniform(-60.0, 60.0))
        return R_from_rotvec([axis[0] * tilt, axis[1] * tilt, 0.0]) @ R_from_rotvec([0, 0, roll])
    if motion == "single-axis":
        return R_from_rotvec([np.radians(rng.uniform(-35.0, 35.0)), 0.0, 0.0])
    if motion == "translation-only":
        return np.eye(3)
    if motion == "small":
        return R_from_rotvec(np.radians(rng.uniform(-1.5, 1.5, size=3)))
    raise ValueError(motion)


def make_scene(
    rng: np.random.Generator,
    setup: Setup,
    n_views: int = 20,
    *,
    pixel_sigma_px: float = 0.15,
    robot_sigma_mm: float = 0.05,
    robot_sigma_deg: float = 0.01,
    motion: str = "full",
    max_tilt_deg: float = 40.0,
    rows: int = 8,
    cols: int = 6,
    square_m: float = 0.03,
) -> Scene:
    camera = Camera(K_DEFAULT, DIST_DEFAULT)
    X, Y = true_transforms(setup)
    P = board_points(rows, cols, square_m)
    centre = P.mean(axis=0)
    Bs: list[Array] = []
    observations: list[ViewObservation] = []
    while len(Bs) < n_views:
        R = _view_rotation(rng, motion, max_tilt_deg)
        p = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.06, 0.06), rng.uniform(0.45, 0.7)])
        B = T_from_R_t(R, p - R @ centre)
        rvec, _ = cv2.Rodrigues(B[:3, :3])
        uv, _ = cv2.projectPoints(P, rvec, B[:3, 3], camera.K, camera.dist)
        uv = uv.reshape(-1, 2)
        if np.any(uv < 20) or np.any(uv[:, 0] > IMAGE_SIZE[0] - 20) or np.any(uv[:, 1] > 1180):
            continue
        uv_noisy = uv + rng.normal(scale=pixel_sigma_px, size=uv.shape)
        ok, rv, tv = cv2.solvePnP(P, uv_noisy, camera.K, camera.dist)
        assert ok
        B_obs = T_from_R_t(cv2.Rodrigues(rv)[0], tv.reshape(3))
        Bs.append(B)
        observations.append(ViewObservation.make(B_obs, uv_noisy, P))
    B_true = np.array(Bs)
    A_true = np.array([Y @ inv_T(B) @ inv_T(X) for B in B_true])
    T_bf_true = A_true if setup is Setup.EYE_IN_HAND else np.array([inv_T(A) for A in A_true])
    noisy = []
    for T in T_bf_true:
        dR = R_from_rotvec(rng.normal(scale=np.radians(robot_sigma_deg), size=3))
        dt = rng.normal(scale=robot_sigma_mm / 1000.0, size=3)
        noisy.append(T @ T_from_R_t(dR, dt))
    return Scene(setup, X, Y, T_bf_true, np.array(noisy), observations, camera, B_true)


def x_error(X_est: Array, X_true: Array) -> tuple[float, float]:
    """(translation error mm, rotation error deg)."""
    dt = 1000.0 * float(np.linalg.norm(X_est[:3, 3] - X_true[:3, 3]))
    D = X_est[:3, :3].T @ X_true[:3, :3]
    ang = float(np.degrees(np.arccos(np.clip((np.trace(D) - 1) / 2, -1, 1))))
    return dt, ang


def assert_close(X_est: Array, X_true: Array, mm: float, deg: float) -> None:
    dt, ang = x_error(X_est, X_true)
    assert dt <= mm and ang <= deg, f"error {dt:.4f} mm / {ang:.4f} deg > {mm} mm / {deg} deg"
