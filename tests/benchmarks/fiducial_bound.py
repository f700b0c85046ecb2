"""Cramér-Rao bound of a fiducial's pose from its geometry alone, for ``bench_fiducial --kinds``.

Independent of the detector: the points a fiducial offers (a marker's 4 corners, a ChArUco
board's inner chessboard corners and optionally its markers' corners, a grid's marker corners),
projected at the scene's pose through the camera (:meth:`CameraModel.point_jacobian`, lens
included), each with isotropic pixel noise ``sigma_px`` per coordinate. The Fisher information
of the pose ``(dtheta, dt)`` in ``cam`` is ``sum_j J_j^T J_j / sigma^2``; its inverse is the
smallest covariance any unbiased estimator from those points can have for one frame; the floor
at the bound is then the monitor's own floor of a check against a reference measured at it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.drift import DriftThresholds, NoiseFloor, configuration_check
from registry.core.fiducial_kinds import BoardFiducial, Fiducial, fiducial_object_points
from registry.core.fiducial_measurement import FiducialMeasurement, pose_jacobian
from registry.core.frames import FramedTransform
from registry.core.targets import CharucoSpec, make_board

__all__ = ["bound_floor", "bound_points", "pose_crb"]

Array = NDArray[np.float64]


def bound_points(fiducial: Fiducial, *, with_marker_corners: bool = False) -> Array:
    """The fiducial's points (M, 3) m in its frame: those its detector measures, plus (with
    ``with_marker_corners``, ChArUco only) the 4 corners of each of its markers."""
    _, P = fiducial_object_points(fiducial)
    if (
        with_marker_corners
        and isinstance(fiducial, BoardFiducial)
        and isinstance(fiducial.spec, CharucoSpec)
    ):
        corners = np.asarray(make_board(fiducial.spec).getObjPoints(), np.float64).reshape(-1, 3)
        P = np.concatenate([P, corners])
    return np.asarray(P, np.float64)


def pose_crb(
    T_cam_fid: FramedTransform,
    P_fid: Array,
    camera: CameraModel,
    sigma_px: float,
    sigma_rt_px: tuple[float, float] | None = None,
) -> Array:
    """Cramér-Rao bound (6, 6) of one frame's pose ``(dtheta, dt)`` (rad, m; in ``cam``) from
    the points ``P_fid`` (M, 3) with ``sigma_px`` noise per image coordinate, or (a square
    marker's corners, as the monitor models them) ``sigma_rt_px``: sigmas along each corner's
    radial (centre to corner, in the image) and tangential axes."""
    J = pose_jacobian(T_cam_fid, P_fid, camera).reshape(-1, 2, 6)
    if sigma_rt_px is None:
        W = np.broadcast_to(np.eye(2) / sigma_px**2, (len(J), 2, 2))
    else:
        uv = camera.project_pose(P_fid, T_cam_fid)
        r = uv - uv.mean(axis=0)
        r /= np.linalg.norm(r, axis=1, keepdims=True)
        t = np.stack([-r[:, 1], r[:, 0]], axis=1)
        sr, st = sigma_rt_px
        W = np.einsum("mi,mj->mij", r, r) / sr**2 + np.einsum("mi,mj->mij", t, t) / st**2
    info = np.einsum("mai,mab,mbj->ij", J, W, J)
    cov = np.linalg.inv(info)
    return np.asarray(0.5 * (cov + cov.T), np.float64)


def bound_floor(
    reference: FiducialMeasurement,
    crb_one_frame: Array,
    n_check: int,
    thresholds: DriftThresholds,
) -> NoiseFloor:
    """The noise floor of a check of ``n_check`` frames against ``reference`` had the reference
    been measured at the bound (its ``n_frames`` frames, each at ``crb_one_frame``): the
    monitor's own prediction and test (same dof), so measured / bound is the estimator's
    inefficiency alone."""
    at_bound = replace(reference, cov=crb_one_frame / reference.n_frames)
    return configuration_check(at_bound, n_check, thresholds)[0]
