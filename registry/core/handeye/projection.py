"""Vectorised pinhole projection with OpenCV's radial-tangential distortion, for many views.

Matches ``cv2.projectPoints`` for 0/4/5/8/12 coefficients (pinned by a test) but projects the
corners of all views in one call, which the refinement evaluates thousands of times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.model import ViewObservation

__all__ = ["Corners", "pack_corners", "project", "transform_points"]

Array = NDArray[np.float64]


def project(K: Array, dist12: Array, P_cam: Array) -> Array:
    """Pixels ``uv`` (M, 2) of points ``P_cam`` (M, 3), metres, in the camera optical frame.

    ``dist12`` is (12,): k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 (zeros where absent).
    """
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = dist12
    # Points at or behind the camera only arise from a wrong hypothesis (an inverted pose, a
    # bad start); clamp depth so they give huge, finite residuals instead of a divide warning.
    z = np.maximum(P_cam[:, 2], 1e-9)
    x = P_cam[:, 0] / z
    y = P_cam[:, 1] / z
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6)
    xy2 = 2.0 * x * y
    xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2 + s3 * r2 + s4 * r4
    # Like cv2.projectPoints, the skew K[0, 1] is ignored (pinned by a test).
    u = K[0, 0] * xd + K[0, 2]
    v = K[1, 1] * yd + K[1, 2]
    return np.stack([u, v], axis=1)


def transform_points(T: Array, P: Array, view: NDArray[np.intp]) -> Array:
    """``T[view[k]] @ P[k]`` for every point: ``T`` (V, 4, 4), ``P`` (M, 3), ``view`` (M,)."""
    R = T[view, :3, :3]
    return np.asarray(np.einsum("mij,mj->mi", R, P) + T[view, :3, 3])


@dataclass(frozen=True, eq=False)
class Corners:
    """The corners of the views that have them, flattened.

    ``uv`` (M, 2) px, ``P_target`` (M, 3) m, ``view`` (M,) index into the list of views given to
    :func:`pack_corners`; ``views`` (V,) the indices of views that have corners.
    """

    uv: Array
    P_target: Array
    view: NDArray[np.intp]
    views: NDArray[np.intp]

    @property
    def empty(self) -> bool:
        return len(self.uv) == 0


def pack_corners(observations: list[ViewObservation]) -> Corners:
    """Flatten the corners of ``observations`` (views without corners are skipped)."""
    uvs, Ps, idx, views = [], [], [], []
    for i, obs in enumerate(observations):
        if obs.uv is None or obs.P_target is None:
            continue
        uvs.append(obs.uv)
        Ps.append(obs.P_target)
        idx.append(np.full(len(obs.uv), i, dtype=np.intp))
        views.append(i)
    if not uvs:
        return Corners(
            np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, np.intp), np.zeros(0, np.intp)
        )
    return Corners(
        np.concatenate(uvs), np.concatenate(Ps), np.concatenate(idx), np.array(views, np.intp)
    )
