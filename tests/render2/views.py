"""Board poses for the second renderer: random views that keep every corner inside the image."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from tests.render2.board import Board
from tests.render2.lens import Lens

__all__ = ["R_about", "look_at_view", "random_view"]

Arr = NDArray[np.float64]


def R_about(axis: Arr, angle: float) -> Arr:
    """Rotation matrix (3, 3) of ``angle`` rad about the unit vector ``axis`` (Rodrigues)."""
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def look_at_view(
    lens: Lens, board: Board, tilt_axis: Arr, tilt: float, roll: float, depth: float, aim_px: Arr
) -> Arr:
    """T_cam_board (4, 4): board centre on the ray of pixel ``aim_px`` at ``depth`` m, the board
    tilted by ``tilt`` rad about ``tilt_axis`` (camera frame) and turned ``roll`` rad in-plane."""
    xy = lens.rays(np.array([aim_px[0]]), np.array([aim_px[1]]))
    ray = np.array([xy[0][0], xy[1][0], 1.0])
    R = R_about(tilt_axis, tilt) @ R_about(np.array([0.0, 0.0, 1.0]), roll)
    x0, x1, y0, y1 = board.extent()
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = depth * ray / np.linalg.norm(ray) - R @ c
    return T


def random_view(
    camera: CameraModel,
    board: Board,
    rng: np.random.Generator,
    square_px: float,
    *,
    max_tilt_deg: float = 35.0,
    border_px: float = 12.0,
    tries: int = 200,
) -> Arr:
    """A random T_cam_board whose squares are about ``square_px`` wide and whose plate lies
    ``border_px`` inside the image (tilt 10..max_tilt_deg about a random in-plane axis, any
    roll, aim anywhere the board fits)."""
    lens = Lens.of(camera)
    w, h = camera.image_size
    s = board.spec
    x0, x1, y0, y1 = board.extent()
    outline = np.array([[x, y, 0.0] for x in np.linspace(x0, x1, 9) for y in (y0, y1)])
    outline = np.vstack([outline, [[x, y, 0.0] for y in np.linspace(y0, y1, 7) for x in (x0, x1)]])
    for _ in range(tries):
        aim = np.array([rng.uniform(0.2, 0.8) * w, rng.uniform(0.2, 0.8) * h])
        xy = lens.rays(aim[:1], aim[1:])
        r = float(np.hypot(xy[0][0], xy[1][0]))
        # local magnification px per rad at the aim point (finite difference of the lens)
        d = 1e-4
        u1, _ = lens.pixels(np.array([r + d]), np.array([0.0]))
        u0, _ = lens.pixels(np.array([r]), np.array([0.0]))
        mag = float((u1[0] - u0[0]) / d) * (1 + r * r) ** -0.5
        depth = mag * s.square_m / square_px
        phi = rng.uniform(0, 2 * np.pi)
        axis = np.array([np.cos(phi), np.sin(phi), 0.0])
        tilt = np.radians(rng.uniform(10.0, max_tilt_deg))
        T = look_at_view(lens, board, axis, tilt, rng.uniform(-np.pi, np.pi), depth, aim)
        P = outline @ T[:3, :3].T + T[:3, 3]
        if np.any(P[:, 2] <= 0.05):
            continue
        uv = lens.project(P)
        if np.all((uv >= border_px) & (uv <= np.array([w, h]) - 1 - border_px)):
            return T
    raise ValueError(f"no view of {square_px} px squares fits the image in {tries} tries")
