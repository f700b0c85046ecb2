"""Bundle adjustment of X, the fixed target pose Y and a correction of every robot pose.

Minimises, with ``scipy.optimize.least_squares``, the residuals of :mod:`.bundle`:

- the reprojection error of every detected corner through the predicted
  ``T_cam_target_i = X^-1 @ A_i'^-1 @ Y``, in units of its view's pixel sigma (views differ:
  distance, obliquity, blur; :func:`estimate_view_sigmas` measures each from its PnP
  residuals), and
- a prior on each robot pose correction ``T_base_flange_i' = T_base_flange_i @ exp(delta_i)``
  (``delta_i`` = rotation vector and translation in the flange frame) in units of the robot
  noise (stated, or estimated from the data by :mod:`.variance`).

Trusting the robot exactly makes X worse once the robot has noise (PITFALLS); the prior lets each
pose move within its noise. The Jacobian is sparse (a view's corners depend on X, Y and that
view's correction only): by default it is computed analytically into that sparse pattern;
``analytic_jacobian=False`` uses finite differences with ``jac_sparsity`` instead (2-4x slower,
kept to check the analytic one). The trust-region steps are solved with LSMR.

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

from registry.core.handeye.bundle import Bundle, make_bundle
from registry.core.handeye.model import Camera, RobotNoise, Setup
from registry.core.handeye.projection import Corners, project, transform_points

__all__ = [
    "Loss",
    "Refinement",
    "estimate_pixel_sigma",
    "estimate_view_sigmas",
    "package_refinement",
    "refine",
    "solve_bundle",
    "start_bundle",
]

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

    def weights(self, r: Array, f_scale: float) -> Array:
        """IRLS weights ``rho'(z)``, ``z = (r / f_scale)^2``, of residuals ``r`` at a solution:
        there ``J^T W r = 0`` and ``J^T W J`` is the Gauss-Newton Hessian."""
        z = (r / f_scale) ** 2
        if self is Loss.SOFT_L1:
            return np.asarray(1.0 / np.sqrt(1.0 + z))
        if self is Loss.HUBER:
            return np.asarray(np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0))))
        if self is Loss.CAUCHY:
            return np.asarray(1.0 / (1.0 + z))
        return np.ones_like(r)


@dataclass(frozen=True, eq=False)
class Refinement:
    """Outcome of :func:`refine`.

    ``X``, ``Y`` (4, 4); ``corrections`` (V, 6): rotation vector (rad) and translation (m) of each
    robot pose correction in the flange frame, for the views in ``views``;
    ``T_base_flange`` (V, 4, 4) the corrected robot poses. ``rms_px``: reprojection RMS with the
    corrected poses; ``prior_rms``: RMS of the corrections in sigmas (about 1 when the robot
    noise is right). ``x_covariance`` (6, 6): covariance of X's right perturbation
    ``X @ exp(rotvec, t)`` (rad, m; in X's child frame) from the robot noise and the pixel
    sigmas, Y and the robot corrections marginalised, scaled by the reduced chi-square when > 1.
    ``bundle``, ``p``: the problem and its solution (for re-use at the solution);
    ``residuals`` (2 M + 6 V,) normalised; ``info_inv`` (12 + 6 V, 12 + 6 V) the inverse
    information matrix in ``p`` units (unscaled by the chi-square); ``noise`` the robot noise
    the prior used; ``loss``, ``f_scale`` the loss minimised.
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
    bundle: Bundle
    p: Array
    residuals: Array
    info_inv: Array
    noise: RobotNoise
    loss: Loss
    f_scale: float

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
    corrections0: Array | None = None,
) -> Refinement:
    """Refine ``X0``, ``Y0`` (4, 4) on the views of ``corners``.

    ``T_base_flange`` (N, 4, 4) metres, indexed like ``corners.view``; only views in
    ``corners.views`` take part. ``pixel_sigma_px``: the corner noise, one value or one per corner
    (M,) (:func:`estimate_view_sigmas`). ``analytic_jacobian=False`` uses finite differences on the
    same sparsity pattern (slower; kept to check the analytic one). ``corrections0`` (V, 6): a
    warm start of the robot corrections (rad, m), e.g. a previous refinement's.

    Three stages, each usable alone: :func:`start_bundle`, :func:`solve_bundle`,
    :func:`package_refinement`.
    """
    bundle, sig, p0 = start_bundle(
        setup, T_base_flange, X0, Y0, camera, corners, robot_noise, pixel_sigma_px, corrections0
    )
    sol = solve_bundle(bundle, p0, loss, f_scale, analytic_jacobian)
    return package_refinement(bundle, sol, sig, corners.views, robot_noise, loss, f_scale)


def start_bundle(
    setup: Setup,
    T_base_flange: Array,
    X0: Array,
    Y0: Array,
    camera: Camera,
    corners: Corners,
    robot_noise: RobotNoise,
    pixel_sigma_px: float | Array,
    corrections0: Array | None = None,
) -> tuple[Bundle, Array, Array]:
    """Stage 1 of :func:`refine`: the problem and where it starts.

    Returns the bundle, the pixel sigma of every corner (M,) and the start ``p0`` in the bundle's
    scaled units (zero corrections, or ``corrections0`` (V, 6) rad, m). Raises ``ValueError``
    for a sigma that is not finite and positive."""
    sig = np.broadcast_to(np.asarray(pixel_sigma_px, dtype=np.float64), (len(corners.uv),))
    if not np.all(np.isfinite(sig) & (sig > 0)):
        raise ValueError("pixel sigma must be finite and > 0 for every corner")
    bundle = make_bundle(setup, T_base_flange, X0, Y0, camera, corners, robot_noise, sig)
    p0 = np.zeros(bundle.shape[1])
    if corrections0 is not None:
        p0[12:] = np.asarray(corrections0).ravel() / bundle.scale[12:]
    return bundle, sig, p0


def solve_bundle(
    bundle: Bundle, p0: Array, loss: Loss, f_scale: float, analytic_jacobian: bool = True
) -> Any:
    """Stage 2 of :func:`refine`: minimise the bundle's residuals from ``p0`` (trust-region
    reflective, LSMR steps); the analytic sparse Jacobian or finite differences on its sparsity
    pattern. Returns scipy's ``OptimizeResult``."""
    rows, cols = bundle.sparsity()
    if analytic_jacobian:
        jac_arg: Any = bundle.jac
        sparsity = None
    else:
        jac_arg = "2-point"
        sparsity = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=bundle.shape)
    return least_squares(
        bundle.fun,
        p0,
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


def package_refinement(
    bundle: Bundle,
    sol: Any,
    sig: Array,
    views: NDArray[np.intp],
    robot_noise: RobotNoise,
    loss: Loss,
    f_scale: float,
) -> Refinement:
    """Stage 3 of :func:`refine`: the :class:`Refinement` at the solution ``sol`` (scipy's
    ``OptimizeResult`` of :func:`solve_bundle`): X, Y, corrected robot poses, RMS figures and
    X's covariance, scaled up by the reduced chi-square when it is above 1."""
    n, m_pix = bundle.n_views, bundle.m_pix
    X, Y, Tbf_c, _ = bundle.state(sol.x)
    r = bundle.fun(sol.x)
    info_inv = _info_inv(bundle.jac(sol.x))
    # Scaled up by the reduced chi-square when the residuals exceed the noise model (never
    # down): an honest uncertainty when the noise is understated.
    chi2_dof = float(np.sum(r**2)) / max(m_pix - 12, 1)
    s6 = bundle.scale[:6]
    x_cov = info_inv[:6, :6] * np.outer(s6, s6) * max(chi2_dof, 1.0)
    return Refinement(
        X=X,
        Y=Y,
        views=views,
        corrections=(sol.x * bundle.scale)[12:].reshape(n, 6),
        T_base_flange=Tbf_c,
        success=bool(sol.success),
        message=str(sol.message),
        cost=float(sol.cost),
        rms_px=float(np.sqrt(np.mean((r[:m_pix].reshape(-1, 2) * sig[:, None]) ** 2) * 2.0)),
        prior_rms=float(np.sqrt(np.mean(r[m_pix:] ** 2))),
        nfev=int(sol.nfev),
        x_covariance=np.asarray(x_cov),
        bundle=bundle,
        p=np.asarray(sol.x),
        residuals=r,
        info_inv=info_inv,
        noise=robot_noise,
        loss=loss,
        f_scale=f_scale,
    )


def _info_inv(J: csr_matrix) -> Array:
    """Inverse of the information matrix ``J^T J`` of the normalised residuals (unweighted by
    the loss: the noise model's information), in parameter units; infinite where singular.

    The information matrix is small (12 + 6 V square): formed sparse, inverted dense.
    """
    info = np.asarray((J.T @ J).toarray())
    try:
        return np.asarray(np.linalg.inv(info))
    except np.linalg.LinAlgError:
        return np.full(info.shape, np.inf)
