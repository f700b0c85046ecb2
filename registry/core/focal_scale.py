"""The focal scale a fiducial's apparent size implies, estimated together with its pose.

A lens that changed (refocused, swapped, thermally drifted) scales the image about the principal
point. Seen through the registered ``K``, a fronto-parallel pattern cannot tell that from a move
along the optical axis; a pattern with depth in the image (tilted, or large against its distance)
can, through its perspective: the near side grows faster than the far side when the camera moves
closer, but not when the focal length grows. :func:`fit_focal_scale` fits the pose and a common
factor ``s`` on ``fx`` and ``fy`` (``K_s = K`` with ``fx, fy`` times ``s``, principal point and
distortion fixed) to every point of every frame, and reports ``s`` with its 1-sigma (one view's:
see the comment in :func:`fit_focal_scale`). How well ``s`` is
observed is the fiducial's business: a board at 0.6 m sees 1 % at many sigma, a single small
marker hardly at all (its ``sigma`` says so).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from registry.core.camera import CameraModel
from registry.core.fiducial import FramePose
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = ["FocalScale", "fit_focal_scale"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FocalScale:
    """``scale``: the factor on ``fx, fy`` that best explains the points (1: the registered
    focal length); ``sigma``: its 1-sigma; ``rms_px``: the reprojection RMS of the 7-parameter
    fit; ``points``: the points it used (every frame's)."""

    scale: float
    sigma: float
    rms_px: float
    points: int


def fit_focal_scale(
    frames: Sequence[FramePose],
    T_cam_fid: FramedTransform,
    camera: CameraModel,
    corner_sigma_px: float,
) -> FocalScale:
    """Pose and focal scale of a static fiducial from ``frames`` (its per-frame detections),
    starting from the combined pose ``T_cam_fid``; ``camera`` the registered intrinsics;
    ``corner_sigma_px`` the corner noise (px per coordinate) the sigma is scaled by.
    Raises :class:`InvalidInput` without frames."""
    if not frames:
        raise InvalidInput("no frames to fit a focal scale to: expected at least one")
    P = np.concatenate([f.P_fid for f in frames])
    uv = np.concatenate([f.uv for f in frames])
    rvec0 = np.asarray(cv2.Rodrigues(T_cam_fid.R)[0], np.float64).reshape(3)
    t0 = T_cam_fid.t

    def residual(p: Array) -> Array:
        # p: rotation vector (rad), translation (mm), focal scale offset (per mille): O(1) steps.
        pred = camera.with_focal_scale(1.0 + p[6] / 1000.0).project_posed(
            P, p[:3], (t0 + p[3:6] / 1000.0).reshape(3, 1)
        )
        return np.asarray((pred - uv).reshape(-1), dtype=np.float64)

    x0 = np.concatenate([rvec0, np.zeros(4)])
    sol = least_squares(residual, x0, method="lm", x_scale=np.array([1e-3] * 3 + [1.0] * 4))
    # The misfit of a view (detector bias at each corner's sub-pixel phase) does not average
    # out over frames of one view, and a moved camera sees other phases: so the noise of ``s``
    # is that of one view with the whole residual (frame noise + misfit), i.e. the
    # Gauss-Newton covariance over all points times the number of frames.
    n_frames = len(frames)
    dof = max(sol.fun.size - 7, 1)
    var = max(float(np.sum(sol.fun**2)) / dof, corner_sigma_px**2)
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * var * n_frames
    sigma = float(np.sqrt(max(cov[6, 6], 0.0))) / 1000.0
    rms = float(np.sqrt(2.0 * np.mean(sol.fun**2)))
    return FocalScale(1.0 + float(sol.x[6]) / 1000.0, sigma, rms, int(P.shape[0]))
