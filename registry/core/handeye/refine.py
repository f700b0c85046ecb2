"""Bundle adjustment of X, the fixed target pose Y and a correction of every robot pose.

Minimises, with ``scipy.optimize.least_squares``,

- the reprojection error of every detected corner through the predicted
  ``T_cam_target_i = X^-1 @ A_i'^-1 @ Y``, in units of its view's pixel sigma (views differ:
  distance, obliquity, blur; :func:`estimate_view_sigmas` measures each from its PnP
  residuals), and
- a prior on each robot pose correction ``T_base_flange_i' = T_base_flange_i @ exp(delta_i)``
  (``delta_i`` = rotation vector and translation in the flange frame) in units of the stated
  robot noise.

Trusting the robot exactly makes X worse once the robot has noise (PITFALLS); the prior lets each
pose move within its stated noise. The Jacobian is sparse (a view's corners depend on X, Y and
that view's correction only): by default it is computed analytically (chain rule through a twist
of each view's ``T_cam_target``) into that sparse pattern; ``analytic_jacobian=False`` uses
finite differences with ``jac_sparsity`` instead (18 evaluations per Jacobian whatever the
number of views; 2-4x slower, kept to check the analytic one). The trust-region steps are solved
with LSMR on the sparse matrix.

The Gauss-Newton covariance of X at the solution, ``(J^T J)^-1`` of the normalised residuals
with the robot corrections and Y marginalised, is X's predicted uncertainty: with the noise
model right it is the Cramér-Rao bound, which the refinement attains (``bench_handeye``).
When the residuals are larger than the noise model says (reduced chi-square above 1) it is
scaled up by the reduced chi-square.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix
from scipy.spatial.transform import Rotation

from registry.core.handeye.model import Camera, RobotNoise, Setup
from registry.core.handeye.projection import Corners, project, transform_points
from registry.core.handeye.residuals import batch_inv

__all__ = ["Loss", "Refinement", "estimate_pixel_sigma", "estimate_view_sigmas", "refine"]

Array = NDArray[np.float64]


VIEW_SIGMA_PRIOR_DOF = 6.0
"""Each view's corner noise is shrunk toward the pooled value (geometrically: in log variance)
with this weight in degrees of freedom, so a view with few corners cannot claim a tiny sigma by
chance."""
XTOL = 1e-8
FTOL = 1e-8
MAX_NFEV = 100


class Loss(enum.Enum):
    """Loss applied to the normalised residuals (``f_scale`` in sigmas)."""

    LINEAR = "linear"
    SOFT_L1 = "soft_l1"
    HUBER = "huber"
    CAUCHY = "cauchy"


@dataclass(frozen=True, eq=False)
class Refinement:
    """Outcome of :func:`refine`.

    ``X``, ``Y`` (4, 4); ``corrections`` (V, 6): rotation vector (rad) and translation (m) of each
    robot pose correction in the flange frame, for the views in ``views``;
    ``T_base_flange`` (V, 4, 4) the corrected robot poses. ``rms_px``: reprojection RMS with the
    corrected poses; ``prior_rms``: RMS of the corrections in sigmas (about 1 when the stated
    noise is right). ``x_covariance`` (6, 6): covariance of X's right perturbation
    ``X @ exp(rotvec, t)`` (rad, m; in X's child frame) from the stated robot noise and the pixel
    sigma, Y and the robot corrections marginalised, scaled by the reduced chi-square when > 1.
    """

    X: Array
    Y: Array
    views: NDArray[np.intp]
    corrections: Array
    T_base_flange: Array
    success: bool
    message: str
    cost: float
    rms_px: float
    prior_rms: float
    nfev: int
    x_covariance: Array

    @property
    def x_sigma_deg(self) -> Array:
        """(3,) predicted 1-sigma of X's rotation about its child frame's axes, degrees."""
        return np.degrees(np.sqrt(np.diag(self.x_covariance)[:3]))

    @property
    def x_sigma_mm(self) -> Array:
        """(3,) predicted 1-sigma of X's translation along its child frame's axes, mm."""
        return 1000.0 * np.sqrt(np.diag(self.x_covariance)[3:])


def estimate_pixel_sigma(camera: Camera, B: Array, corners: Corners) -> float:
    """Per-coordinate pixel noise (px) from the PnP residuals of ``B`` (N, 4, 4), dof-corrected."""
    P_cam = transform_points(B, corners.P_target, corners.view)
    r = project(camera.K, camera.dist, P_cam) - corners.uv
    dof = max(r.size - 6 * len(corners.views), 1)
    return max(float(np.sqrt(np.sum(r**2) / dof)), 0.01)


def estimate_view_sigmas(
    camera: Camera, B: Array, corners: Corners, prior_dof: float = VIEW_SIGMA_PRIOR_DOF
) -> Array:
    """Per-corner pixel noise (M,) px: each view's from its own PnP residuals (``B`` (N, 4, 4)),
    dof-corrected and shrunk toward the pooled value in log variance with ``prior_dof`` degrees
    of freedom.

    Weighting each view by its own noise is what makes the refinement efficient when views
    differ (rendered virtual cell, 30 seeds, low robot noise: eye-in-hand X translation error
    18 % lower than with one pooled sigma, eye-to-hand 5 %, rotation 13-14 % lower in both;
    ``bench_handeye_rendered``)."""
    P_cam = transform_points(B, corners.P_target, corners.view)
    r2 = np.sum((project(camera.K, camera.dist, P_cam) - corners.uv) ** 2, axis=1)
    ss = np.bincount(corners.view, weights=r2)[corners.views]
    n = np.bincount(corners.view)[corners.views]
    dof = np.maximum(2 * n - 6, 1)
    pooled2 = estimate_pixel_sigma(camera, B, corners) ** 2
    own2 = np.maximum(ss / dof, 1e-8)
    view2 = np.exp((dof * np.log(own2) + prior_dof * np.log(pooled2)) / (dof + prior_dof))
    per_view = np.zeros(int(corners.views.max()) + 1)
    per_view[corners.views] = np.maximum(np.sqrt(view2), 0.01)
    return np.asarray(per_view[corners.view])


def _exp(xi: Array) -> Array:
    """(K, 4, 4) transforms from (K, 6) rotation vectors (rad) and translations (m)."""
    T = np.zeros((len(xi), 4, 4))
    T[:, :3, :3] = Rotation.from_rotvec(xi[:, :3]).as_matrix()
    T[:, :3, 3] = xi[:, 3:]
    T[:, 3, 3] = 1.0
    return T


def _sparsity(view_local: NDArray[np.intp], n_views: int) -> tuple[NDArray[np.intp], ...]:
    """Row and column indices of the non-zeros of the Jacobian, in the order :func:`_jac` fills.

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


def refine(
    setup: Setup,
    T_base_flange: Array,
    X0: Array,
    Y0: Array,
    camera: Camera,
    corners: Corners,
    robot_noise: RobotNoise,
    pixel_sigma_px: float | Array,
    loss: Loss = Loss.SOFT_L1,
    f_scale: float = 3.0,
    analytic_jacobian: bool = True,
) -> Refinement:
    """Refine ``X0``, ``Y0`` (4, 4) on the views of ``corners``.

    ``T_base_flange`` (N, 4, 4) metres, indexed like ``corners.view``; only views in
    ``corners.views`` take part. ``pixel_sigma_px``: the corner noise, one value or one per corner
    (M,) (:func:`estimate_view_sigmas`). ``analytic_jacobian=False`` uses finite differences on the
    same sparsity pattern (slower; kept to check the analytic one).
    """
    sig = np.broadcast_to(np.asarray(pixel_sigma_px, dtype=np.float64), (len(corners.uv),))
    if not np.all(np.isfinite(sig) & (sig > 0)):
        raise ValueError("pixel sigma must be finite and > 0 for every corner")
    views = corners.views
    n = len(views)
    local = np.full(int(views.max()) + 1, -1, dtype=np.intp)
    local[views] = np.arange(n)
    view_local = local[corners.view]
    Tbf = T_base_flange[views]
    P = corners.P_target
    uv_obs = corners.uv
    sig_prior = np.tile([robot_noise.sigma_rad] * 3 + [robot_noise.sigma_m] * 3, n)

    # Parameters are scaled to be O(1): X and Y perturbations in mrad and mm, robot corrections
    # in units of their sigma, so the trust region is round and the prior residual is the
    # parameter itself.
    scale = np.concatenate([np.full(12, 1e-3), sig_prior])
    eye_in_hand = setup is Setup.EYE_IN_HAND
    m_pix = 2 * len(view_local)
    rows, cols = _sparsity(view_local, n)

    def state(p: Array) -> tuple[Array, Array, Array, Array]:
        xi = (p * scale).reshape(-1, 6)
        E = _exp(xi)
        return X0 @ E[0], Y0 @ E[1], Tbf @ E[2:], xi

    def predict(p: Array) -> tuple[Array, Array, Array, Array, Array]:
        X, Y, Tbf_c, xi = state(p)
        X_inv = batch_inv(X[None])[0]
        A_inv = batch_inv(Tbf_c) if eye_in_hand else Tbf_c
        B_pred = X_inv @ A_inv @ Y
        return X_inv, Tbf_c, B_pred, transform_points(B_pred, P, view_local), xi

    def fun(p: Array) -> Array:
        P_cam = predict(p)[3]
        r_pix = ((project(camera.K, camera.dist, P_cam) - uv_obs) / sig[:, None]).ravel()
        return np.concatenate([r_pix, p[12:]])

    def jac(p: Array) -> csr_matrix:
        # Chain rule through a left twist eta of each view's T_cam_target (P' = P + w x P + v):
        # Y -> Y E(z): eta = Ad(B) z;  X -> X E(z): eta = -z;  robot pose T E(z): eta =
        # Ad(X^-1 T) z (eye-to-hand) or -Ad(X^-1) z (eye-in-hand).
        X_inv, Tbf_c, B_pred, P_cam, xi = predict(p)
        D = _param_to_twist(xi) * scale.reshape(-1, 1, 6)
        dP = np.concatenate([-_skew(P_cam), np.broadcast_to(np.eye(3), (len(P_cam), 3, 3))], 2)
        Jp = (_projection_jacobian(camera, P_cam) @ dP) / sig[:, None, None]  # (M, 2, 6)
        JX = -Jp @ D[0]
        JY = Jp @ (_adjoint(B_pred) @ D[1])[view_local]
        G = -_adjoint(X_inv[None]) @ D[2:] if eye_in_hand else _adjoint(X_inv @ Tbf_c) @ D[2:]
        Jd = Jp @ G[view_local]
        data = np.concatenate([JX, JY, Jd], axis=2).reshape(m_pix * 18)
        values = np.concatenate([data, np.ones(6 * n)])
        return csr_matrix((values, (rows, cols)), shape=(m_pix + 6 * n, 12 + 6 * n))

    if analytic_jacobian:
        jac_arg: Any = jac
        sparsity = None
    else:
        jac_arg = "2-point"
        sparsity = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(m_pix + 6 * n, 12 + 6 * n))
    sol = least_squares(
        fun,
        np.zeros(12 + 6 * n),
        jac=jac_arg,
        jac_sparsity=sparsity,
        method="trf",
        tr_solver="lsmr",
        tr_options={"atol": 1e-12, "btol": 1e-12, "maxiter": 400},
        loss=loss.value,
        f_scale=f_scale,
        xtol=XTOL,
        ftol=FTOL,
        max_nfev=MAX_NFEV,
    )
    X, Y, Tbf_c, _ = state(sol.x)
    r = fun(sol.x)
    # Scaled up by the reduced chi-square when the residuals exceed the noise model (never
    # down): an honest uncertainty when the stated noise is too low.
    chi2_dof = float(np.sum(r**2)) / max(m_pix - 12, 1)
    x_cov = _x_covariance(jac(sol.x), scale[:6]) * max(chi2_dof, 1.0)
    return Refinement(
        X=X,
        Y=Y,
        views=views,
        corrections=(sol.x * scale)[12:].reshape(n, 6),
        T_base_flange=Tbf_c,
        success=bool(sol.success),
        message=str(sol.message),
        cost=float(sol.cost),
        rms_px=float(np.sqrt(np.mean((r[:m_pix].reshape(-1, 2) * sig[:, None]) ** 2) * 2.0)),
        prior_rms=float(np.sqrt(np.mean(r[m_pix:] ** 2))),
        nfev=int(sol.nfev),
        x_covariance=x_cov,
    )


def _x_covariance(J: csr_matrix, x_scale: Array) -> Array:
    """(6, 6) covariance of X's first six parameters from the Jacobian ``J`` of the normalised
    residuals (unweighted by the loss: the noise model's information), in rad and m.

    Inverts only what is needed: the information matrix is small (12 + 6 V square), dense.
    """
    info = (J.T @ J).toarray()
    try:
        cov = np.linalg.inv(info)[:6, :6]
    except np.linalg.LinAlgError:
        return np.full((6, 6), np.inf)
    return np.asarray(cov * np.outer(x_scale, x_scale))
