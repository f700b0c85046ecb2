"""Re-anchoring: a corrected hand-eye X from the fiducial, with its propagated covariance, and
the evidence that the lens did not change (which would make the correction wrong).

After a confirmed drift with unchanged intrinsics the camera moved, not the fiducial: the
commissioned ``T_base_fid`` (the reference ``A``) and the fiducial measured now in the camera
(``B = T_cam_fid``) give the camera's pose again,

- eye-to-hand: ``X' = T_base_cam = A @ inv(B)``;
- eye-in-hand: ``X' = T_flange_cam = inv(T_base_flange) @ A @ inv(B)`` through the robot's check
  pose (taken as exact: the robot returns to it with its repeatability, not in the covariance).

Covariances. ``A``'s and ``B``'s are those of :mod:`registry.core.fiducial_measurement`: left
perturbations ``(dtheta, dt)`` in their parent frame (``R' = exp([dtheta]x) R``, ``t' = t + dt``).
X's is the hand-eye solver's convention (:mod:`registry.core.handeye.result`): the right
perturbation ``X' = X @ [exp([w]x), v]`` (``w`` rad, ``v`` m, both in the camera frame). To first
order, with ``R = R_X'`` (equally ``R_base_cam``) and ``t_B`` the fiducial's position in the camera:

    w = R^T a_theta - b_theta
    v = R^T a_t + [t_B]x R^T a_theta - [t_B]x b_theta - b_t

so ``Cov_X' = J_A Cov_A J_A^T + J_B Cov_B J_B^T`` (the robot pose, exact, drops out of the
right perturbation), each measurement's covariance widened by the misfit of its view
(:func:`view_misfit_factor`). ``A`` was measured through the previous X, so X' inherits that X's own
error: where the previous version states a 1-sigma, it is added (isotropic per block, moved to
X' by the adjoint of ``inv(X') @ X``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = [
    "Reanchored",
    "adjoint",
    "isotropic_cov",
    "reanchor_hand_eye",
    "reanchor_jacobians",
    "skew",
    "view_misfit_factor",
]

Array = NDArray[np.float64]


def skew(v: Array) -> Array:
    """The cross-product matrix (3, 3) of ``v`` (3,)."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def adjoint(T: Array) -> Array:
    """Adjoint (6, 6) of a (4, 4) transform for twists ordered (rotation, translation)."""
    R, t = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    Ad[3:, :3] = skew(t) @ R
    return Ad


def isotropic_cov(sigma_m: float, sigma_rad: float) -> Array:
    """(6, 6) covariance of ``(dtheta, dt)`` with ``sigma_rad`` per rotation axis and
    ``sigma_m`` per translation axis."""
    return np.diag([sigma_rad**2] * 3 + [sigma_m**2] * 3)


def view_misfit_factor(measurement: FiducialMeasurement, n_frames: int) -> float:
    """Variance factor (>= 1) that turns the covariance of the mean of ``n_frames`` frames of
    one view into that of the pose from a *new* view.

    The frame-to-frame corner noise (``corner_sigma_px``) averages over frames; the misfit of a
    view (each corner's detector bias at its sub-pixel phase: ``rms_px`` beyond that noise)
    does not, and a camera that moved by pixels sees other phases, so it is new noise of one
    view: ``1 + n_frames * sigma_misfit^2 / sigma_corner^2`` for an isotropic corner noise.
    A drift check leaves it out (reference and check see the same phases); re-anchoring after
    a move cannot.
    """
    sigma = measurement.corner_sigma_px
    if sigma <= 0.0:
        return 1.0
    misfit2 = max(measurement.rms_px**2 / 2.0 - sigma**2, 0.0)
    return 1.0 + n_frames * misfit2 / sigma**2


def reanchor_jacobians(R_base_cam: Array, t_cam_fid: Array) -> tuple[Array, Array]:
    """``(J_A, J_B)`` (6, 6) each: X's right perturbation w.r.t. the reference's and the
    measurement's left perturbations (module docstring). ``R_base_cam`` (3, 3);
    ``t_cam_fid`` (3,) m."""
    Rt = np.asarray(R_base_cam, dtype=np.float64).T
    S = skew(np.asarray(t_cam_fid, dtype=np.float64))
    J_A = np.zeros((6, 6))
    J_A[:3, :3] = Rt
    J_A[3:, :3] = S @ Rt
    J_A[3:, 3:] = Rt
    J_B = np.zeros((6, 6))
    J_B[:3, :3] = -np.eye(3)
    J_B[3:, :3] = -S
    J_B[3:, 3:] = -np.eye(3)
    return J_A, J_B


@dataclass(frozen=True)
class Reanchored:
    """The corrected X (``T_base_cam`` or ``T_flange_cam``) and its covariance ``cov`` (6, 6) of
    the right perturbation (rad, m; camera frame). ``cov_fiducial`` is the part from the
    reference and the measurement alone (what the fiducial adds); ``cov`` adds the previous X's
    stated uncertainty. ``correction``: ``inv(X_previous) @ X'`` (``cam`` -> ``cam``: how far the
    camera moved, in its own frame)."""

    X: FramedTransform
    cov: Array
    cov_fiducial: Array
    correction: FramedTransform

    @property
    def sigma_mm(self) -> tuple[float, float, float]:
        """1-sigma of X's translation along the camera axes x, y, z, mm."""
        d = np.sqrt(np.clip(np.diag(self.cov)[3:], 0.0, None)) * 1000.0
        return (float(d[0]), float(d[1]), float(d[2]))

    @property
    def sigma_deg(self) -> tuple[float, float, float]:
        """1-sigma of X's rotation about the camera axes x, y, z, deg."""
        d = np.degrees(np.sqrt(np.clip(np.diag(self.cov)[:3], 0.0, None)))
        return (float(d[0]), float(d[1]), float(d[2]))

    def mahalanobis(self, X_true: FramedTransform) -> float:
        """Squared Mahalanobis distance of ``X_true`` from X under ``cov`` (chi-square(6) when
        the covariance is right): for tests against the virtual cell's truth."""
        E = self.X.inverse() @ X_true
        e = np.concatenate([Rotation.from_matrix(E.R).as_rotvec(), E.t])
        return float(e @ np.linalg.solve(self.cov, e))


def reanchor_hand_eye(
    reference: FiducialMeasurement,
    measured: FiducialMeasurement,
    previous: FramedTransform,
    *,
    T_base_flange: FramedTransform | None = None,
    previous_cov: Array | None = None,
) -> Reanchored:
    """The corrected X from the reference ``T_base_fid`` (``reference.T``, covariance in
    ``base``) and ``T_cam_fid`` measured now (``measured.T``, covariance in ``cam``).

    ``previous``: the X the reference was measured through (``T_base_cam`` eye-to-hand, or
    ``T_flange_cam`` eye-in-hand, which needs ``T_base_flange``, the robot's check pose).
    ``previous_cov`` (6, 6): its right-perturbation covariance, if known. Raises
    :class:`InvalidInput` on frames that do not fit.
    """
    A, B = reference.T, measured.T
    if (A.parent, A.child) != ("base", "fid") or (B.parent, B.child) != ("cam", "fid"):
        raise InvalidInput(
            f"re-anchoring needs T_base_fid and T_cam_fid, got {A.name} and {B.name}"
        )
    T_base_cam = A @ B.inverse()
    if (previous.parent, previous.child) == ("base", "cam"):
        X = T_base_cam
    elif (previous.parent, previous.child) == ("flange", "cam"):
        if T_base_flange is None:
            raise InvalidInput(
                "eye-in-hand re-anchoring needs the robot's check pose T_base_flange"
            )
        X = T_base_flange.inverse() @ T_base_cam
    else:
        raise InvalidInput(f"hand-eye must be T_base_cam or T_flange_cam, got {previous.name}")
    J_A, J_B = reanchor_jacobians(T_base_cam.R, B.t)
    # The reference's misfit is taken at the measurement's level (same fiducial and camera;
    # a stored reference keeps no corner noise).
    f_A = view_misfit_factor(measured, reference.n_frames)
    f_B = view_misfit_factor(measured, measured.n_frames)
    cov_fid = f_A * J_A @ reference.cov @ J_A.T + f_B * J_B @ measured.cov @ J_B.T
    correction = previous.inverse() @ X
    cov = cov_fid.copy()
    if previous_cov is not None:
        Ad = adjoint(correction.inverse().matrix)  # inv(X') @ X_previous
        cov = cov + Ad @ np.asarray(previous_cov, dtype=np.float64) @ Ad.T
    cov = 0.5 * (cov + cov.T)
    return Reanchored(X, cov, 0.5 * (cov_fid + cov_fid.T), correction)
