"""An eye-in-hand cell for the second renderer: a random X, a board on the table, robot poses that
see it, and what a KUKA controller reports (X Y Z mm, A B C deg about Z, Y', X'').

The KUKA conversion is written out here (``R = Rz(A) Ry(B) Rx(C)``), and the benchmark reads the
rows back through calwatch's ``kuka`` preset: a convention slip on either side shows up as a
failed solve, not as a silent agreement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from tests.render2.board import Board
from tests.render2.views import R_about, random_view

__all__ = ["Cell", "kuka_rows", "make_cell", "noisy_poses"]

Arr = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Cell:
    """True ``X`` = T_flange_cam, ``T_base_board``, per view ``T_cam_board`` and
    ``T_base_flange`` (N, 4, 4), metres."""

    X: Arr
    T_base_board: Arr
    T_cam_board: Arr
    T_base_flange: Arr


def _inv(T: Arr) -> Arr:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def make_cell(
    camera: CameraModel,
    board: Board,
    rng: np.random.Generator,
    n_views: int = 18,
    square_px: tuple[float, float] = (26.0, 38.0),
) -> Cell:
    """A random eye-in-hand cell: the camera 60-110 mm off the flange looking roughly along the
    flange's z, the board flat on the table 0.5-0.7 m in front of the robot, ``n_views`` views
    with squares ``square_px`` wide, tilted up to 40 deg, any roll."""
    axis = rng.normal(size=3)
    X = np.eye(4)
    X[:3, :3] = R_about(axis, np.radians(rng.uniform(5, 25))) @ R_about(
        np.array([0.0, 0.0, 1.0]), rng.uniform(-np.pi, np.pi)
    )
    X[:3, 3] = [rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.06), rng.uniform(0.06, 0.11)]
    Tbb = np.eye(4)
    # printed face up: the board's z (into the board) points down
    Tbb[:3, :3] = R_about(np.array([0.0, 0.0, 1.0]), rng.uniform(-0.5, 0.5)) @ np.diag([1, -1, -1])
    Tbb[:3, 3] = [rng.uniform(0.5, 0.7), rng.uniform(-0.15, 0.15), rng.uniform(0.0, 0.1)]
    views = np.array(
        [
            random_view(camera, board, rng, rng.uniform(*square_px), max_tilt_deg=40.0)
            for _ in range(n_views)
        ]
    )
    Tbf = np.array([Tbb @ _inv(T) @ _inv(X) for T in views])
    return Cell(X, Tbb, views, Tbf)


def noisy_poses(
    T_base_flange: Arr, rng: np.random.Generator, sigma_mm: float, sigma_deg: float
) -> Arr:
    """What the robot reports: each true pose with per-axis Gaussian translation ``sigma_mm``
    (base frame) and per-axis rotation ``sigma_deg`` (flange frame)."""
    out = []
    for T in T_base_flange:
        M = T.copy()
        w = np.radians(sigma_deg) * rng.normal(size=3)
        ang = float(np.linalg.norm(w))
        if ang > 0:
            M[:3, :3] = M[:3, :3] @ R_about(w, ang)
        M[:3, 3] += 1e-3 * sigma_mm * rng.normal(size=3)
        out.append(M)
    return np.array(out)


def kuka_rows(T_base_flange: Arr) -> list[list[float]]:
    """KUKA rows ``[X, Y, Z, A, B, C]`` (mm, deg; R = Rz(A) Ry(B) Rx(C)) of (N, 4, 4) poses,
    rounded as a controller prints them (1e-4 mm, 1e-5 deg)."""
    rows = []
    for T in T_base_flange:
        R = T[:3, :3]
        B = np.arcsin(-np.clip(R[2, 0], -1, 1))
        A = np.arctan2(R[1, 0], R[0, 0])
        C = np.arctan2(R[2, 1], R[2, 2])
        xyz = np.round(1000.0 * T[:3, 3], 4)
        abc = np.round(np.degrees([A, B, C]), 5)
        rows.append([float(v) for v in (*xyz, *abc)])
    return rows
