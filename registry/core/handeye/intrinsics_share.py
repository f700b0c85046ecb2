"""How much of X's uncertainty comes from the intrinsics' error.

The bundle adjustment treats K and the distortion as exact; when they were calibrated from the
same images (the usual case on a real cell) their error moves X too, and a sigma that ignores it
is too small. To first order (implicit function theorem at the solution ``p`` of the normalised
problem ``r(p, k)``):

    dp/dk = -(J_p^T J_p)^-1 J_p^T J_k,   cov_X(K) = S Sigma_k S^T,  S = rows of X in dp/dk

with ``k = (fx, fy, cx, cy, distortion...)`` and ``J_k`` by central differences of the pixel
residuals. ``Sigma_k`` (:func:`intrinsics_prior`) is, in order of preference, the full
covariance stored with the intrinsics when calwatch calibrated them
(:mod:`registry.core.intrinsics_covariance`), standard deviations the caller states (taken as
independent), or else derived from the hand-eye views themselves as if K were calibrated from
them (each view's board pose free: the Schur complement of the poses in the information matrix
of corners, pose and k), which is what an intrinsics calibration on the same images would
report.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.core.camera import CameraModel, DistortionFamily
from registry.core.handeye.bundle import Bundle, pose_jacobian
from registry.core.handeye.model import Camera
from registry.core.handeye.projection import project, transform_points
from registry.errors import InvalidInput

__all__ = [
    "IntrinsicsPrior",
    "IntrinsicsSource",
    "intrinsics_parameters",
    "intrinsics_prior",
    "intrinsics_x_covariance",
    "sigma_from_std",
    "views_intrinsics_covariance",
]

Array = NDArray[np.float64]


def intrinsics_parameters(camera: Camera) -> int:
    """How many of ``(fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, ...)`` are in play: 4 when the
    distortion is all zero (an ideal or undistorted camera), else 4 + at least 5."""
    nz = np.flatnonzero(camera.dist)
    return 4 if len(nz) == 0 else 4 + max(5, int(nz[-1]) + 1)


def _perturbed(camera: Camera, j: int, h: float) -> Camera:
    K, d = camera.K.copy(), camera.dist.copy()
    if j < 4:
        r, c = [(0, 0), (1, 1), (0, 2), (1, 2)][j]
        K[r, c] += h
    else:
        d[j - 4] += h
    return Camera(K, d)


def _dk(camera: Camera, n_k: int, residual: Callable[[Camera], Array]) -> Array:
    """(rows, n_k) central differences of ``residual(camera)`` over the intrinsics (steps of
    1e-3 px for K, 1e-6 for the distortion coefficients)."""
    cols = []
    for j in range(n_k):
        h = 1e-3 if j < 4 else 1e-6
        cols.append(
            (residual(_perturbed(camera, j, h)) - residual(_perturbed(camera, j, -h))) / (2 * h)
        )
    return np.stack(cols, axis=1)


def views_intrinsics_covariance(bundle: Bundle, B: Array) -> Array:
    """(n_k, n_k) covariance of the intrinsics as calibrated from the bundle's corners with
    each view's board pose ``B`` (V, 4, 4) ``T_cam_target`` free (corner sigmas as weighted)."""
    cam = bundle.camera
    n_k = intrinsics_parameters(cam)
    P_cam = transform_points(B, bundle.P, bundle.view_local)

    def residual(c: Camera) -> Array:
        return ((project(c.K, c.dist, P_cam) - bundle.uv) / bundle.sig[:, None]).ravel()

    Jk = _dk(cam, n_k, residual).reshape(len(P_cam), 2, n_k)
    Jpose = pose_jacobian(cam, P_cam) / bundle.sig[:, None, None]
    S = np.zeros((n_k, n_k))
    for v in range(bundle.n_views):
        at = bundle.view_local == v
        jk = Jk[at].reshape(-1, n_k)
        jp = Jpose[at].reshape(-1, 6)
        cross = jk.T @ jp
        S += jk.T @ jk - cross @ np.linalg.solve(jp.T @ jp, cross.T)
    return np.asarray(np.linalg.inv(S))


def intrinsics_x_covariance(bundle: Bundle, p: Array, info_inv: Array, sigma_k: Array) -> Array:
    """(6, 6) covariance of X's right perturbation (rad, m) from the intrinsics' covariance
    ``sigma_k`` (n_k, n_k) at the solution ``p`` (``info_inv`` the inverse information matrix of
    the normalised problem, :attr:`~.refine.Refinement.info_inv`)."""
    n_k = len(sigma_k)

    def residual(c: Camera) -> Array:
        return bundle.pixel_residuals(p, camera=c)

    Jk = _dk(bundle.camera, n_k, residual)
    Jp = bundle.jac(p)[: bundle.m_pix]
    dp_dk = -info_inv @ (Jp.T @ Jk)
    S = dp_dk[:6] * bundle.scale[:6, None]
    return np.asarray(S @ sigma_k @ S.T)


def sigma_from_std(std: Sequence[float], n_k: int) -> Array:
    """(n_k, n_k) diagonal covariance from standard deviations of (fx, fy, cx, cy, dist...);
    parameters beyond ``std`` are taken as exact."""
    s = np.zeros(n_k)
    vals = np.asarray(std, dtype=np.float64)[:n_k]
    s[: len(vals)] = vals
    return np.diag(s**2)


class IntrinsicsSource(StrEnum):
    """Where the intrinsics' covariance in X's sigma came from."""

    STORED = "stored"
    """The full covariance of the calibration (stored with calwatch's intrinsics)."""
    STATED = "stated"
    """Standard deviations the caller stated (independent; zeros for an exact camera)."""
    DERIVED = "derived"
    """None known: derived from the hand-eye views as if K were calibrated from them."""


@dataclass(frozen=True, eq=False)
class IntrinsicsPrior:
    """The intrinsics' covariance ``sigma_k`` (n_k, n_k) in the order of the solve's
    :class:`Camera` (fx, fy, cx, cy, k1 k2 p1 p2 k3 ...), or stated standard deviations ``std``
    (sized at the solve's camera by :func:`sigma_from_std`), or neither to derive it from the
    views; ``source`` and ``note`` say which, and why when a stored one could not be used."""

    sigma_k: Array | None
    source: IntrinsicsSource
    note: str = ""
    std: tuple[float, ...] | None = None


def intrinsics_prior(
    camera: Camera | CameraModel | None,
    std: Sequence[float] | None,
    covariance: ArrayLike | None,
) -> IntrinsicsPrior:
    """The prior for ``camera`` from stated standard deviations ``std`` or a stored
    ``covariance`` (4 + n, 4 + n) of ``(fx, fy, cx, cy, distortion...)`` in the camera model's
    own coefficient order (not both). A covariance of a model the solve handles by undistorting
    the corners (fisheye, the tilted 14-coefficient model) is not in the solve's parameters:
    then the share is derived from the views, and ``note`` says so."""
    if std is not None and covariance is not None:
        raise InvalidInput("give the intrinsics' standard deviations or their covariance, not both")
    if covariance is None:
        if std is None:
            return IntrinsicsPrior(None, IntrinsicsSource.DERIVED)
        return IntrinsicsPrior(None, IntrinsicsSource.STATED, std=tuple(float(v) for v in std))
    C = np.array(covariance, dtype=np.float64)
    n_coeff = len(camera.dist) if isinstance(camera, CameraModel) else None
    if C.ndim != 2 or C.shape[0] != C.shape[1] or not np.all(np.isfinite(C)):
        raise InvalidInput(f"intrinsics covariance of shape {C.shape}: expected a finite square")
    if n_coeff is not None and C.shape[0] != 4 + n_coeff:
        raise InvalidInput(
            f"intrinsics covariance is {C.shape[0]} x {C.shape[0]} but the camera has "
            f"{n_coeff} distortion coefficients: expected {4 + n_coeff} (fx, fy, cx, cy, ...)"
        )
    if isinstance(camera, CameraModel) and (
        camera.model is not DistortionFamily.RADTAN or len(camera.dist) > 12
    ):
        return IntrinsicsPrior(
            None,
            IntrinsicsSource.DERIVED,
            f"the stored covariance of a {camera.model.value} model with {len(camera.dist)} "
            "coefficients is not propagated (the solve undistorts its corners)",
        )
    if C.shape[0] > 16:
        raise InvalidInput(f"intrinsics covariance is {C.shape[0]} square: at most 16 (K + 12)")
    return IntrinsicsPrior(C, IntrinsicsSource.STORED)
