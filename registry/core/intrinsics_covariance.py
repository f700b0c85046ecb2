"""The full covariance of calibrated intrinsics, from the projection Jacobian at the solution.

OpenCV's ``calibrateCameraExtended`` reports only standard deviations, and nothing for the
fisheye model; the parameters are strongly correlated (fx with fy and k1, the principal point
with the tangential terms), and a consumer that propagates the intrinsics' error (the hand-eye
sigma, :mod:`registry.core.handeye.intrinsics_share`) needs the correlations. Here, with every
view's board pose a nuisance parameter:

    Sigma_k = s^2 (sum_v  J_kv^T J_kv - J_kv^T J_pv (J_pv^T J_pv)^-1 J_pv^T J_kv)^-1

(the Schur complement of the poses in the Gauss-Newton information matrix), ``J_kv`` and
``J_pv`` the pixel Jacobians of view ``v`` with respect to the intrinsics and its pose (OpenCV's
``projectPoints`` Jacobians, exact for every distortion model), ``s^2`` the per-coordinate
corner variance estimated from the residuals with the degrees of freedom of the whole solve —
the same estimate OpenCV's standard deviations are the diagonal of.

The parameter order is ``(fx, fy, cx, cy, distortion...)`` with the distortion in OpenCV's
order for the model (``k1 k2 p1 p2 k3 [k4 k5 k6 [s1..s4 [tx ty]]]``, fisheye ``k1..k4``);
px for the first four, unitless for the coefficients.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.distortion import DistortionModel
from registry.errors import CalibrationError

__all__ = ["calibration_covariance", "projection_jacobians"]

Array = NDArray[np.float64]


def projection_jacobians(
    P: Array, T_cam_target: Array, K: Array, D: Array, model: DistortionModel
) -> tuple[Array, Array, Array]:
    """Projected pixels (N, 2) of board points ``P`` (N, 3) m seen at ``T_cam_target`` (4, 4),
    with their Jacobians (2 N, 4 + n) with respect to ``(fx, fy, cx, cy, distortion...)`` and
    (2 N, 6) with respect to the pose's ``(rvec, tvec)`` (rows ``u0, v0, u1, ...``)."""
    rvec = cv2.Rodrigues(np.ascontiguousarray(T_cam_target[:3, :3]))[0]
    tvec = np.ascontiguousarray(T_cam_target[:3, 3]).reshape(3, 1)
    obj = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 1, 3)
    if model.is_fisheye:
        uv, J = cv2.fisheye.projectPoints(obj, rvec, tvec, K, D)
        J = np.asarray(J, dtype=np.float64)
        # columns: f (2), c (2), k (4), rvec (3), tvec (3), skew (1; fixed at zero)
        jk, jp = J[:, :8], J[:, 8:14]
    else:
        uv, J = cv2.projectPoints(obj, rvec, tvec, K, D)
        J = np.asarray(J, dtype=np.float64)
        # columns: rvec (3), tvec (3), f (2), c (2), distortion (n)
        jk, jp = J[:, 6 : 10 + len(D)], J[:, :6]
    out = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    return out, np.asarray(jk, dtype=np.float64), np.asarray(jp, dtype=np.float64)


def calibration_covariance(
    object_points: Sequence[Array],
    image_points: Sequence[Array],
    poses: Sequence[Array],
    K: Array,
    D: Array,
    model: DistortionModel,
    *,
    fix_aspect_ratio: bool = False,
) -> Array:
    """(4 + n, 4 + n) covariance of ``(fx, fy, cx, cy, distortion...)`` of a calibration with
    per-view board points (N_v, 3) m, their detected pixels (N_v, 2) and solved poses
    ``T_cam_target`` (4, 4); ``fix_aspect_ratio``: fx was tied to fy (fx / fy fixed), so the
    two move together. Raises :class:`CalibrationError` when the information matrix is singular
    (the views do not determine the intrinsics)."""
    D = np.asarray(D, dtype=np.float64).reshape(-1)
    n_k = 4 + len(D)
    # Free parameters: with a fixed aspect ratio fx = a fy, so fx's column folds into fy's.
    M = np.eye(n_k)
    if fix_aspect_ratio:
        M = np.delete(M, 0, axis=1)
        M[0, 0] = K[0, 0] / K[1, 1]
    n_free = M.shape[1]
    info = np.zeros((n_free, n_free))
    sq, rows = 0.0, 0
    for P, uv_obs, T in zip(object_points, image_points, poses, strict=True):
        uv, jk, jp = projection_jacobians(P, T, K, D, model)
        jk = jk @ M
        sq += float(np.sum((uv - uv_obs) ** 2))
        rows += uv.size
        cross = jk.T @ jp
        info += jk.T @ jk - cross @ np.linalg.solve(jp.T @ jp, cross.T)
    dof = rows - n_free - 6 * len(poses)
    if dof <= 0:
        raise CalibrationError(
            f"{rows} corner coordinates cannot determine {n_free} intrinsics and "
            f"{len(poses)} view poses: more views are needed for a covariance"
        )
    try:
        inv = np.linalg.inv(info)
    except np.linalg.LinAlgError as exc:
        raise CalibrationError(
            "the views do not determine the intrinsics (singular information matrix): "
            "add views at other distances and tilts"
        ) from exc
    cov = (sq / dof) * (M @ inv @ M.T)
    return np.asarray(0.5 * (cov + cov.T))
