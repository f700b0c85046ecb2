"""Target pose per view (PnP) from detected corners: the bridge from detection to the solve."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike

from registry.core.camera import CameraModel
from registry.core.frames import T_from_R_t
from registry.core.handeye.model import ViewObservation
from registry.errors import InvalidInput

__all__ = ["MIN_PNP_POINTS", "observation_from_corners"]

MIN_PNP_POINTS = 4


def observation_from_corners(
    image_points: ArrayLike, object_points: ArrayLike, camera: CameraModel
) -> ViewObservation | None:
    """A :class:`ViewObservation` (``T_cam_target`` by PnP + the corners), ``None`` below 4 points.

    ``image_points`` (N, 2) px, ``object_points`` (N, 3) m in the target frame (planar boards
    and markers alike). PnP is ``SOLVEPNP_SQPNP`` (global, no planar two-fold flip) refined by
    Levenberg-Marquardt, on undistorted normalised points so every distortion model works.
    """
    uv = np.asarray(image_points, dtype=np.float64).reshape(-1, 2)
    P = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
    if len(uv) != len(P):
        raise InvalidInput(f"{len(uv)} image points but {len(P)} object points: expected equal")
    if len(uv) < MIN_PNP_POINTS:
        return None
    xy = camera.undistort_points(uv)
    ok, rvec, tvec = cv2.solvePnP(P, xy, np.eye(3), None, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(P, xy, np.eye(3), None, rvec, tvec)
    T = T_from_R_t(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
    return ViewObservation.make(T, uv, P)
