"""The hand-eye bundle-adjustment problem: normalised residuals and their sparse Jacobian.

Parameters ``p`` (12 + 6 V,), scaled to be O(1): X's and Y's right perturbations in mrad and
mm, then each view's robot pose correction ``T_base_flange_i' = T_base_flange_i @ exp(delta_i)``
(rotation vector, translation; flange frame) in units of its stated sigma. Residuals: every
corner's reprojection error in units of its pixel sigma (2 M rows, x and y interleaved), then
the robot corrections themselves (6 V rows: the prior). :func:`~.refine.refine` minimises them;
the variance-component estimate, the leave-one-view-out and the intrinsics propagation reuse the
same residuals and Jacobian at the solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.spatial.transform import Rotation

from registry.core.handeye.model import Camera, RobotNoise, Setup
from registry.core.handeye.projection import Corners, project, transform_points
from registry.core.handeye.residuals import batch_inv

__all__ = ["Bundle", "make_bundle", "pose_jacobian"]

Array = NDArray[np.float64]


def _exp(xi: Array) -> Array:
    """(K, 4, 4) transforms from (K, 6) rotation vectors (rad) and translations (m)."""
    T = np.zeros((len(xi), 4, 4))
    T[:, :3, :3] = Rotation.from_rotvec(xi[:, :3]).as_matrix()
    T[:, :3, 3] = xi[:, 3:]
    T[:, 3, 3] = 1.0
    return T


def _sparsity(view_local: NDArray[np.intp], n_views: int) -> tuple[NDArray[np.intp], ...]:
    """Row and column indices of the non-zeros of the Jacobian, in the order ``jac`` fills.

    Each pixel row depends on X (6), Y (6) and its view's correction (6); each prior row on its
    own parameter only.
    """
    m_pix = 2 * len(view_local)
    rows = np.repeat(np.arange(m_pix), 18)
    block = np.concatenate([np.arange(12), np.zeros(6, np.intp)])
    cols = np.tile(block, (m_pix, 1))
    cols[:, 12:] = 12 + 6 * np.repeat(view_local, 2)[:, None] + np.arange(6)[None, :]
    prior = np.arange(6 * n_views)
    return (
        np.concatenate([rows, m_pix + prior]),
        np.concatenate([cols.ravel(), 12 + prior]),
    )


def _skew(w: Array) -> Array:
    """(K, 3, 3) cross-product matrices of (K, 3) vectors."""
    S = np.zeros((len(w), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return S


def _adjoint(T: Array) -> Array:
    """(K, 6, 6) adjoints of (K, 4, 4) transforms for twists ordered (rotation, translation)."""
    R = T[:, :3, :3]
    Ad = np.zeros((len(T), 6, 6))
    Ad[:, :3, :3] = R
    Ad[:, 3:, 3:] = R
    Ad[:, 3:, :3] = _skew(T[:, :3, 3]) @ R
    return Ad


def _param_to_twist(xi: Array) -> Array:
    """(K, 6, 6): d(right twist)/d(xi) for ``E(xi) = [R(rotvec), t]`` (right Jacobian of SO(3))."""
    w = xi[:, :3]
    th = np.linalg.norm(w, axis=1)[:, None, None]
    W = _skew(w)
    small = th < 1e-8
    th_s = np.where(small, 1.0, th)
    a = np.where(small, 0.5, (1.0 - np.cos(th_s)) / th_s**2)
    b = np.where(small, 1.0 / 6.0, (th_s - np.sin(th_s)) / th_s**3)
    D = np.zeros((len(xi), 6, 6))
    D[:, :3, :3] = np.eye(3) - a * W + b * (W @ W)
    D[:, 3:, 3:] = np.transpose(Rotation.from_rotvec(w).as_matrix(), (0, 2, 1))
    return D


def _projection_jacobian(camera: Camera, P_cam: Array) -> Array:
    """(M, 2, 3) d(uv)/d(P_cam) by central differences of the vectorised projection."""
    J = np.zeros((len(P_cam), 2, 3))
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        J[:, :, k] = (
            project(camera.K, camera.dist, P_cam + d) - project(camera.K, camera.dist, P_cam - d)
        ) / (2 * h)
    return J


def pose_jacobian(camera: Camera, P_cam: Array) -> Array:
    """(M, 2, 6) d(uv)/d(eta) for a left twist eta = (w, v) of ``T_cam_target`` applied to the
    points ``P_cam`` (M, 3) m (``P' = P + w x P + v``)."""
    dP = np.concatenate([-_skew(P_cam), np.broadcast_to(np.eye(3), (len(P_cam), 3, 3))], 2)
    return np.asarray(_projection_jacobian(camera, P_cam) @ dP)


@dataclass(frozen=True, eq=False)
class Bundle:
    """One bundle-adjustment problem (see the module docstring for ``p``).

    ``X0``, ``Y0`` (4, 4) the linearisation points; ``Tbf`` (V, 4, 4) the measured robot poses
    of the views taking part; ``view_local`` (M,) each corner's index into them; ``sig`` (M,)
    corner sigmas px; ``scale`` (12 + 6 V,) parameter units (rad, m per unit of ``p``).
    """

    setup: Setup
    camera: Camera
    X0: Array
    Y0: Array
    Tbf: Array
    P: Array
    uv: Array
    view_local: NDArray[np.intp]
    sig: Array
    scale: Array

    @property
    def n_views(self) -> int:
        return len(self.Tbf)

    @property
    def m_pix(self) -> int:
        """Number of pixel residual rows (2 per corner)."""
        return 2 * len(self.uv)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.m_pix + 6 * self.n_views, 12 + 6 * self.n_views)

    def sparsity(self) -> tuple[NDArray[np.intp], ...]:
        return _sparsity(self.view_local, self.n_views)

    def state(self, p: Array) -> tuple[Array, Array, Array, Array]:
        """``(X, Y, corrected T_base_flange (V, 4, 4), xi (2 + V, 6))`` at ``p``."""
        xi = (p * self.scale).reshape(-1, 6)
        E = _exp(xi)
        return self.X0 @ E[0], self.Y0 @ E[1], self.Tbf @ E[2:], xi

    def predict(self, p: Array) -> tuple[Array, Array, Array, Array, Array]:
        """``(X^-1, corrected poses, T_cam_target (V, 4, 4), P_cam (M, 3), xi)`` at ``p``."""
        X, Y, Tbf_c, xi = self.state(p)
        X_inv = batch_inv(X[None])[0]
        A_inv = batch_inv(Tbf_c) if self.setup is Setup.EYE_IN_HAND else Tbf_c
        B_pred = X_inv @ A_inv @ Y
        return X_inv, Tbf_c, B_pred, transform_points(B_pred, self.P, self.view_local), xi

    def pixel_residuals(self, p: Array, camera: Camera | None = None) -> Array:
        """(2 M,) normalised reprojection residuals at ``p`` (through ``camera`` if given)."""
        cam = camera or self.camera
        P_cam = self.predict(p)[3]
        return ((project(cam.K, cam.dist, P_cam) - self.uv) / self.sig[:, None]).ravel()

    def fun(self, p: Array) -> Array:
        """(2 M + 6 V,) every normalised residual at ``p``."""
        return np.concatenate([self.pixel_residuals(p), p[12:]])

    def jac(self, p: Array) -> csr_matrix:
        """Analytic sparse Jacobian of :meth:`fun` at ``p``.

        Chain rule through a left twist eta of each view's T_cam_target (P' = P + w x P + v):
        Y -> Y E(z): eta = Ad(B) z;  X -> X E(z): eta = -z;  robot pose T E(z): eta =
        Ad(X^-1 T) z (eye-to-hand) or -Ad(X^-1) z (eye-in-hand).
        """
        X_inv, Tbf_c, B_pred, P_cam, xi = self.predict(p)
        vl = self.view_local
        D = _param_to_twist(xi) * self.scale.reshape(-1, 1, 6)
        Jp = pose_jacobian(self.camera, P_cam) / self.sig[:, None, None]
        JX = -Jp @ D[0]
        JY = Jp @ (_adjoint(B_pred) @ D[1])[vl]
        if self.setup is Setup.EYE_IN_HAND:
            G = -_adjoint(X_inv[None]) @ D[2:]
        else:
            G = _adjoint(X_inv @ Tbf_c) @ D[2:]
        Jd = Jp @ G[vl]
        data = np.concatenate([JX, JY, Jd], axis=2).reshape(self.m_pix * 18)
        values = np.concatenate([data, np.ones(6 * self.n_views)])
        rows, cols = self.sparsity()
        return csr_matrix((values, (rows, cols)), shape=self.shape)


def make_bundle(
    setup: Setup,
    T_base_flange: Array,
    X0: Array,
    Y0: Array,
    camera: Camera,
    corners: Corners,
    robot_noise: RobotNoise,
    sig: Array,
) -> Bundle:
    """The problem on the views of ``corners`` (``T_base_flange`` (N, 4, 4) indexed like
    ``corners.view``), corner sigmas ``sig`` (M,) px."""
    views = corners.views
    local = np.full(int(views.max()) + 1, -1, dtype=np.intp)
    local[views] = np.arange(len(views))
    sig_prior = np.tile([robot_noise.sigma_rad] * 3 + [robot_noise.sigma_m] * 3, len(views))
    return Bundle(
        setup=setup,
        camera=camera,
        X0=X0,
        Y0=Y0,
        Tbf=T_base_flange[views],
        P=corners.P_target,
        uv=corners.uv,
        view_local=local[corners.view],
        sig=sig,
        scale=np.concatenate([np.full(12, 1e-3), sig_prior]),
    )
