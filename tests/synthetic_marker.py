"""Synthetic frames of one ArUco marker with plain OpenCV: ground truth for the fiducial tests.

The marker (``cv2.aruco.generateImageMarker``) on a white plate is warped by the homography of a
pinhole camera ``K`` (no distortion) at a known ``T_cam_fid``, rendered ``supersample`` times finer,
blurred (optics) and area-averaged down, so the rendered edges sit where the projection puts them.
Per-frame sensor noise (read + shot) is added separately so one clean render serves many frames.
Only a region of interest around the marker is rendered; the rest of the frame is flat background.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.fiducial import MarkerFiducial

PLATE_SCALE = 1.6
"""Side of the white plate the marker is printed on, in marker sides (ArUco needs a quiet zone)."""


def make_K(f_px: float, size_wh: tuple[int, int]) -> NDArray[np.float64]:
    """Pinhole camera matrix with the principal point at the image centre."""
    w, h = size_wh
    return np.array([[f_px, 0.0, (w - 1) / 2.0], [0.0, f_px, (h - 1) / 2.0], [0.0, 0.0, 1.0]])


def render_marker(
    fiducial: MarkerFiducial,
    K: NDArray[np.float64],
    T_cam_fid: NDArray[np.float64],
    size_wh: tuple[int, int],
    *,
    supersample: int = 8,
    blur_sigma_px: float = 0.7,
    black: float = 30.0,
    white: float = 220.0,
    background: float = 90.0,
    margin_px: int = 24,
) -> NDArray[np.float32]:
    """Noise-free float32 frame (H, W) of the marker at ``T_cam_fid`` (4, 4; m)."""
    w, h = size_wh
    f = supersample
    L = PLATE_SCALE * fiducial.side_m
    cells = 7 if "5X5" in fiducial.dictionary else 8
    side_src = 100 * cells
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, fiducial.dictionary))
    marker = cv2.aruco.generateImageMarker(d, fiducial.marker_id, side_src)
    S = round(side_src * PLATE_SCALE)
    src = np.full((S, S), 255, np.uint8)
    o = (S - side_src) // 2
    src[o : o + side_src, o : o + side_src] = marker
    # Keep the plate exactly PLATE_SCALE marker sides: the marker spans [o, o + side_src) pixels.
    L = S / side_src * fiducial.side_m
    A = np.array([[L / S, 0.0, -L / 2.0], [0.0, -L / S, L / 2.0], [0.0, 0.0, 1.0]])
    A[0, 2] += 0.5 * L / S
    A[1, 2] -= 0.5 * L / S
    Rt = T_cam_fid[:3, [0, 1, 3]]
    H_low = K @ Rt @ A
    corners = np.array([[-L / 2, L / 2], [L / 2, L / 2], [L / 2, -L / 2], [-L / 2, -L / 2]])
    pc = (K @ (T_cam_fid[:3, :3] @ np.c_[corners, np.zeros(4)].T + T_cam_fid[:3, 3:4])).T
    uv = pc[:, :2] / pc[:, 2:3]
    x0 = max(int(np.floor(uv[:, 0].min())) - margin_px, 0)
    y0 = max(int(np.floor(uv[:, 1].min())) - margin_px, 0)
    x1 = min(int(np.ceil(uv[:, 0].max())) + margin_px, w)
    y1 = min(int(np.ceil(uv[:, 1].max())) + margin_px, h)
    M_out = np.array(
        [[f, 0.0, -f * x0 + (f - 1) / 2.0], [0.0, f, -f * y0 + (f - 1) / 2.0], [0.0, 0.0, 1.0]]
    )
    H = M_out @ H_low
    src_f = (black + (white - black) * (src.astype(np.float32) / 255.0)).astype(np.float32)
    hi = cv2.warpPerspective(
        src_f,
        H,
        ((x1 - x0) * f, (y1 - y0) * f),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=background,
    )
    if blur_sigma_px > 0:
        hi = cv2.GaussianBlur(hi, (0, 0), blur_sigma_px * f)
    roi = cv2.resize(hi, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    frame = np.full((h, w), background, np.float32)
    frame[y0:y1, x0:x1] = roi
    return frame


def add_noise(
    clean: NDArray[np.float32],
    rng: np.random.Generator,
    *,
    read_sigma: float = 2.0,
    shot_gain: float = 0.05,
) -> NDArray[np.uint8]:
    """uint8 frame: ``clean`` plus Gaussian read noise and signal-dependent shot noise (DN)."""
    sigma = np.sqrt(read_sigma**2 + shot_gain * np.maximum(clean, 0.0))
    noisy = clean + sigma * rng.standard_normal(clean.shape, dtype=np.float32)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def true_corners(
    fiducial: MarkerFiducial, K: NDArray[np.float64], T_cam_fid: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Projected marker corners (4, 2) px in OpenCV order."""
    from registry.core.fiducial import marker_object_points

    P = marker_object_points(fiducial.side_m)
    pc = (T_cam_fid[:3, :3] @ P.T + T_cam_fid[:3, 3:4]).T @ K.T
    return pc[:, :2] / pc[:, 2:3]


def nudge_camera(
    T_cam_fid: NDArray[np.float64], T_cam_camnew: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``T_camnew_fid`` after the camera moved by ``T_cam_camnew`` (its new pose in the old)."""
    from registry.core.frames import inv_T

    return inv_T(T_cam_camnew) @ T_cam_fid


def small_scene() -> tuple[
    MarkerFiducial, tuple[int, int], NDArray[np.float64], NDArray[np.float64]
]:
    """The fast test scene: VGA, f = 600 px, a 100 mm marker at 0.6 m seen at ~30 degrees."""
    from registry.core.frames import T_from_R_t
    from registry.core.rotations import R_from_rotvec

    fid = MarkerFiducial("DICT_5X5_250", 7, 0.1)
    size = (640, 480)
    K = make_K(600.0, size)
    # Marker facing the camera (its +z towards the camera, i.e. flipped about x), then tilted.
    R = R_from_rotvec([0.4, 0.3, 0.1]) @ R_from_rotvec([np.pi, 0.0, 0.0])
    return fid, size, K, T_from_R_t(R, [0.02, -0.01, 0.6])
