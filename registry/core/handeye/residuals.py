"""Residuals of a hand-eye solution: fixed-target consistency and reprojection RMS.

For each view the implied fixed target pose is ``Y_i = A_i @ X @ B_i`` (eye-in-hand
``T_base_target_i = T_base_flange_i @ X @ T_cam_target_i``; eye-to-hand ``T_flange_target_i =
T_flange_base_i @ X @ T_cam_target_i``). A correct X makes them agree; their spread about a
robust mean is the consistency residual. Reprojection projects the board corners through the
predicted ``T_cam_target_i = X^-1 @ A_i^-1 @ Y`` and compares with the detected pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from registry.core.handeye.model import Camera
from registry.core.handeye.projection import Corners, project, transform_points

__all__ = [
    "MethodSpread",
    "Residuals",
    "angles_between",
    "batch_inv",
    "compute_residuals",
    "method_spread",
    "predicted_cam_target",
    "project_mean_R",
    "reprojection_errors",
    "robust_mean_T",
]

Array = NDArray[np.float64]


def batch_inv(T: Array) -> Array:
    """Inverse of each rigid transform in ``T`` (N, 4, 4)."""
    out = np.zeros_like(T)
    Rt = np.transpose(T[:, :3, :3], (0, 2, 1))
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, T[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


def angles_between(R1: Array, R2: Array) -> Array:
    """Angles (N,), radians, of ``R1_k^T R2_k`` for rotations (N, 3, 3) or (3, 3) broadcast."""
    D = np.einsum("...ji,...jk->...ik", R1, R2)
    return np.asarray(Rotation.from_matrix(D.reshape(-1, 3, 3)).magnitude())


def project_mean_R(Rs: Array) -> Array:
    """Chordal L2 mean (3, 3) of rotations ``Rs`` (N, 3, 3): the SO(3) projection of their sum."""
    U, _, Vt = np.linalg.svd(Rs.sum(axis=0))
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)))])
    return np.asarray(U @ D @ Vt)


def robust_mean_T(Ts: Array, scale_m: float) -> Array:
    """Robust mean (4, 4) of transforms ``Ts`` (N, 4, 4).

    Start from the coordinate-wise median translation and the chordal mean rotation, drop samples
    whose distance (translation + rotation times ``scale_m``) exceeds 3x the median distance, and
    average the rest. ``scale_m`` converts radians to metres (the working distance).
    """
    T = np.eye(4)
    T[:3, 3] = np.median(Ts[:, :3, 3], axis=0)
    T[:3, :3] = project_mean_R(Ts[:, :3, :3])
    d = np.linalg.norm(Ts[:, :3, 3] - T[:3, 3], axis=1) + scale_m * angles_between(
        T[:3, :3], Ts[:, :3, :3]
    )
    keep = d <= max(3.0 * float(np.median(d)), 1e-12)
    T[:3, 3] = Ts[keep, :3, 3].mean(axis=0)
    T[:3, :3] = project_mean_R(Ts[keep, :3, :3])
    return T


def predicted_cam_target(A: Array, X: Array, Y: Array) -> Array:
    """``T_cam_target_i = X^-1 @ A_i^-1 @ Y`` (N, 4, 4) for robot side ``A`` (N, 4, 4)."""
    Xi = batch_inv(X[None])[0]
    return np.asarray(Xi @ batch_inv(A) @ Y)


@dataclass(frozen=True)
class Residuals:
    """Measured residuals of one hand-eye solution (X and the fixed target pose Y).

    Consistency: distance of each view's implied target pose ``A_i X B_i`` from their robust mean,
    mm and deg. ``score_mm`` = mean translation + mean rotation at the working distance (the
    median camera-target distance), the one number used to rank solutions without pixels.
    ``cam_target_vs_pnp_*``: mean distance between the predicted ``X^-1 A_i^-1 Y`` and the PnP
    ``T_cam_target_i``. Reprojection RMS (px) over every corner of the views used, robot poses
    as measured; ``None`` without corner pixels.
    """

    consistency_mean_mm: float
    consistency_max_mm: float
    consistency_mean_deg: float
    consistency_max_deg: float
    score_mm: float
    cam_target_vs_pnp_mean_mm: float
    cam_target_vs_pnp_mean_deg: float
    reprojection_rms_px: float | None
    per_view_mm: tuple[float, ...]
    per_view_deg: tuple[float, ...]
    per_view_rms_px: tuple[float, ...] | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "consistency_mean_mm": self.consistency_mean_mm,
            "consistency_max_mm": self.consistency_max_mm,
            "consistency_mean_deg": self.consistency_mean_deg,
            "consistency_max_deg": self.consistency_max_deg,
            "score_mm": self.score_mm,
            "cam_target_vs_pnp_mean_mm": self.cam_target_vs_pnp_mean_mm,
            "cam_target_vs_pnp_mean_deg": self.cam_target_vs_pnp_mean_deg,
            "reprojection_rms_px": self.reprojection_rms_px,
            "per_view_mm": list(self.per_view_mm),
            "per_view_deg": list(self.per_view_deg),
            "per_view_rms_px": None if self.per_view_rms_px is None else list(self.per_view_rms_px),
        }


def reprojection_errors(camera: Camera, B_pred: Array, corners: Corners) -> Array:
    """Pixel error norms (M,) of ``corners`` under predicted ``T_cam_target`` ``B_pred``."""
    P_cam = transform_points(B_pred, corners.P_target, corners.view)
    uv = project(camera.K, camera.dist, P_cam)
    return np.asarray(np.linalg.norm(uv - corners.uv, axis=1))


def compute_residuals(
    A: Array,
    B: Array,
    X: Array,
    Y: Array | None = None,
    camera: Camera | None = None,
    corners: Corners | None = None,
) -> tuple[Array, Residuals]:
    """``(Y, residuals)`` for solution ``X`` (and ``Y``, robust mean of ``A_i X B_i`` if None).

    ``A``, ``B`` (N, 4, 4) as in :mod:`model`; ``corners.view`` indexes these N views.
    """
    scale_m = float(np.median(np.linalg.norm(B[:, :3, 3], axis=1)))
    Ys = A @ X @ B
    if Y is None:
        Y = robust_mean_T(Ys, scale_m)
    d_mm = 1000.0 * np.linalg.norm(Ys[:, :3, 3] - Y[:3, 3], axis=1)
    d_deg = np.degrees(angles_between(Y[:3, :3], Ys[:, :3, :3]))
    B_pred = predicted_cam_target(A, X, Y)
    p_mm = 1000.0 * np.linalg.norm(B_pred[:, :3, 3] - B[:, :3, 3], axis=1)
    p_deg = np.degrees(angles_between(B_pred[:, :3, :3], B[:, :3, :3]))
    rms: float | None = None
    per_view_rms: tuple[float, ...] | None = None
    if camera is not None and corners is not None and not corners.empty:
        err = reprojection_errors(camera, B_pred, corners)
        rms = float(np.sqrt(np.mean(err**2)))
        per_view_rms = tuple(
            float(np.sqrt(np.mean(err[corners.view == v] ** 2))) for v in corners.views
        )
    res = Residuals(
        consistency_mean_mm=float(d_mm.mean()),
        consistency_max_mm=float(d_mm.max()),
        consistency_mean_deg=float(d_deg.mean()),
        consistency_max_deg=float(d_deg.max()),
        score_mm=float(d_mm.mean() + np.radians(d_deg.mean()) * scale_m * 1000.0),
        cam_target_vs_pnp_mean_mm=float(p_mm.mean()),
        cam_target_vs_pnp_mean_deg=float(p_deg.mean()),
        reprojection_rms_px=rms,
        per_view_mm=tuple(float(v) for v in d_mm),
        per_view_deg=tuple(float(v) for v in d_deg),
        per_view_rms_px=per_view_rms,
    )
    return Y, res


@dataclass(frozen=True)
class MethodSpread:
    """Distance of each method's X from a reference X: ``per_method`` rows of (method, mm,
    deg), and their maxima."""

    max_mm: float
    max_deg: float
    per_method: tuple[tuple[str, float, float], ...]


def method_spread(
    named: Sequence[tuple[str, Array]], X_ref: Array, exclude_from_max: frozenset[str] = frozenset()
) -> MethodSpread:
    """Spread of the named solutions ``[(method, X (4, 4))]`` about ``X_ref`` (4, 4); the maxima
    leave out ``exclude_from_max`` (unless nothing else is left)."""
    rows = []
    for name, X in named:
        d_mm = 1000.0 * float(np.linalg.norm(X[:3, 3] - X_ref[:3, 3]))
        d_deg = float(np.degrees(angles_between(X[:3, :3], X_ref[:3, :3])[0]))
        rows.append((name, d_mm, d_deg))
    core = [r for r in rows if r[0] not in exclude_from_max] or rows
    return MethodSpread(
        max((r[1] for r in core), default=0.0), max((r[2] for r in core), default=0.0), tuple(rows)
    )
