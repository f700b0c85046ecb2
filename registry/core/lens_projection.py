"""Projection, its derivatives and pose refinement of points through either OpenCV lens family.

What the fiducial pose needs of a camera, for radial-tangential (``cv2.projectPoints``, any of
OpenCV's coefficient counts) and the 4-coefficient fisheye (``cv2.fisheye``, equidistant) alike:
a 4-coefficient vector is ambiguous (radtan ``k1, k2, p1, p2`` or fisheye ``k1..k4``), so every
function takes ``fisheye`` explicitly. Pixels ``uv`` (M, 2) px (OpenCV convention), object points
``P`` (M, 3) m, ``rvec``/``tvec`` (3,) the pose of their frame in ``cam`` (rad, m), ``K`` (3, 3)
px, ``dist`` (n,) OpenCV coefficients.

OpenCV has no Levenberg-Marquardt pose refinement for the fisheye model (``solvePnPRefineLM``
is radtan only; ``cv2.fisheye.solvePnP`` minimises in undistorted normalised coordinates), so the
fisheye refinement here minimises the reprojection error in the image, as the radtan one does.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["pnp_inputs", "point_jacobian", "project", "refine_pose"]

Array = NDArray[np.float64]

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-13)
_LM_ITERATIONS = 50
_LM_STEP_TOL = 1e-12


def _fisheye(P: Array, rvec: Array, tvec: Array, K: Array, dist: Array) -> tuple[Array, Array]:
    uv, J = cv2.fisheye.projectPoints(
        np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 1, 3),
        np.ascontiguousarray(rvec, dtype=np.float64).reshape(3, 1),
        np.ascontiguousarray(tvec, dtype=np.float64).reshape(3, 1),
        np.ascontiguousarray(K, dtype=np.float64),
        np.ascontiguousarray(dist, dtype=np.float64),
    )
    # Jacobian columns: f (2), c (2), k (4), rvec (3), tvec (3), skew (1).
    return np.asarray(uv, np.float64).reshape(-1, 2), np.asarray(J, np.float64)[:, 8:14]


def project(P: Array, rvec: Array, tvec: Array, K: Array, dist: Array, *, fisheye: bool) -> Array:
    """Pixels (M, 2) of ``P`` (M, 3) seen through ``rvec``, ``tvec``."""
    if fisheye:
        return _fisheye(P, rvec, tvec, K, dist)[0]
    uv, _ = cv2.projectPoints(P, rvec, tvec, K, dist)
    return np.asarray(uv, dtype=np.float64).reshape(-1, 2)


def point_jacobian(P_cam: Array, K: Array, dist: Array, *, fisheye: bool) -> Array:
    """``d uv / d p_cam`` (M, 2, 3), px/m, of camera-frame points ``P_cam`` (M, 3), lens
    included (the derivative w.r.t. ``tvec`` at ``rvec = tvec = 0``)."""
    zero = np.zeros(3)
    if fisheye:
        J = _fisheye(P_cam, zero, zero, K, dist)[1][:, 3:6]
    else:
        _, Jcv = cv2.projectPoints(P_cam, zero, zero, K, dist)
        J = np.asarray(Jcv, dtype=np.float64)[:, 3:6]
    return J.reshape(-1, 2, 3)


def pnp_inputs(uv: Array, K: Array, dist: Array, *, fisheye: bool) -> tuple[Array, Array, Array]:
    """``(points, K, dist)`` to hand OpenCV's PnP initialisers (IPPE, SQPnP): the pixels with the
    camera for radtan; for fisheye, the undistorted normalised coordinates (M, 2) with
    ``K = I`` and no distortion (the initialisers know only the radtan model)."""
    if not fisheye:
        return uv, K, dist
    xy = cv2.fisheye.undistortPoints(
        np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 1, 2),
        K,
        dist,
        None,
        None,
        None,
        _UNDISTORT_CRITERIA,
    )
    return np.asarray(xy, np.float64).reshape(-1, 2), np.eye(3), np.zeros(0)


def refine_pose(
    P: Array, uv: Array, K: Array, dist: Array, rvec: Array, tvec: Array, *, fisheye: bool
) -> tuple[Array, Array]:
    """``(rvec, tvec)`` (3, 1) minimising the reprojection error of ``P`` against ``uv`` in the
    image (px), Levenberg-Marquardt from ``rvec``, ``tvec``."""
    if not fisheye:
        r, t = cv2.solvePnPRefineLM(P, uv, K, dist, rvec.copy(), tvec.copy())
        return np.asarray(r, np.float64), np.asarray(t, np.float64)
    x = np.concatenate([np.asarray(rvec, np.float64).ravel(), np.asarray(tvec, np.float64).ravel()])
    target = np.asarray(uv, np.float64).ravel()
    proj, J = _fisheye(P, x[:3], x[3:], K, dist)
    r = target - proj.ravel()
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(_LM_ITERATIONS):
        A = J.T @ J
        try:
            step = np.linalg.solve(A + lam * np.diag(np.diag(A)), J.T @ r)
        except np.linalg.LinAlgError:  # unobservable pose: the caller's conditioning test says so
            break
        x_new = x + step
        proj_new, J_new = _fisheye(P, x_new[:3], x_new[3:], K, dist)
        r_new = target - proj_new.ravel()
        cost_new = float(r_new @ r_new)
        if cost_new <= cost:
            x, J, r, cost, lam = x_new, J_new, r_new, cost_new, max(lam / 10.0, 1e-12)
            if np.linalg.norm(step) <= _LM_STEP_TOL * (1.0 + np.linalg.norm(x)):
                break
        else:
            lam *= 10.0
            if lam > 1e12:
                break
    return x[:3].reshape(3, 1), x[3:].reshape(3, 1)
