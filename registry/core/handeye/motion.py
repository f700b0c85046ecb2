"""Relative motions of the generic ``A_i X B_i = Y`` and the invariants they must satisfy.

For views ``i``, ``j``: ``M_ij = A_i^-1 A_j`` (robot side) and ``N_ij = B_i B_j^-1`` (camera side)
obey ``M_ij X = X N_ij``. Whatever X is, both have the same rotation angle and ``R_M = R_X R_N
R_X^T``; these X-free facts let the diagnostics judge the data before any solver runs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from registry.core.handeye.residuals import batch_inv

__all__ = [
    "angle_gaps_deg",
    "pairs",
    "relative_motions",
    "rotation_from_axes",
    "rotation_residuals_deg",
    "rotvecs",
]

Array = NDArray[np.float64]


def pairs(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index arrays ``(i, j)`` of all pairs ``i < j`` of ``n`` views."""
    i, j = np.triu_indices(n, k=1)
    return i.astype(np.intp), j.astype(np.intp)


def relative_motions(A: Array, B: Array) -> tuple[Array, Array]:
    """``(M, N)``, each (P, 4, 4), over all pairs of views (order of :func:`pairs`)."""
    i, j = pairs(len(A))
    M = batch_inv(A[i]) @ A[j]
    N = B[i] @ batch_inv(B[j])
    return M, N


def rotvecs(T: Array) -> Array:
    """Rotation vectors (K, 3), radians, of the rotation blocks of ``T`` (K, 4, 4)."""
    return np.asarray(Rotation.from_matrix(T[:, :3, :3]).as_rotvec())


def angle_gaps_deg(A: Array, B: Array) -> Array:
    """(P,) ``|angle(M_ij) - angle(N_ij)|`` in degrees over all pairs: ~0 for consistent data."""
    M, N = relative_motions(A, B)
    return np.asarray(
        np.degrees(np.abs(np.linalg.norm(rotvecs(M), axis=1) - np.linalg.norm(rotvecs(N), axis=1)))
    )


def rotation_from_axes(M: Array, N: Array) -> Array:
    """R_X (3, 3) from ``rotvec(M) = R_X rotvec(N)`` by weighted Kabsch (Park's rotation step).

    Pairs with rotations under 1 degree are ignored (their axes are noise).
    """
    a = rotvecs(M)
    b = rotvecs(N)
    keep = np.linalg.norm(a, axis=1) > np.radians(1.0)
    a, b = (a[keep], b[keep]) if keep.sum() >= 2 else (a, b)
    H = b.T @ a
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(Vt.T @ U.T)))])
    return np.asarray(Vt.T @ D @ U.T)


def rotation_residuals_deg(A: Array, B: Array) -> tuple[Array, Array]:
    """``(R_X, residuals)``: R_X fitted from the axes, and per pair the angle (deg) between
    ``R_M`` and ``R_X R_N R_X^T`` (P,), the rotational part of the AX=XB residual.

    Small for consistent data whatever the motion (with one rotation axis R_X is not unique but
    the residual stays small); large when robot or target poses are inverted or their rotations
    are read in the wrong convention.
    """
    M, N = relative_motions(A, B)
    R_M, R_N = M[:, :3, :3], N[:, :3, :3]

    def residual(R_X: Array) -> Array:
        # Angle of R_M^T R_X R_N R_X^T: no rotation-vector sign ambiguity near 180 degrees.
        D = np.transpose(R_M, (0, 2, 1)) @ R_X @ R_N @ R_X.T
        return np.asarray(Rotation.from_matrix(D).magnitude())

    R_X = rotation_from_axes(M, N)
    for _ in range(2):
        # Refit on the pairs that agree, so one bad view (it spoils N-1 pairs) cannot drag R_X.
        r = residual(R_X)
        keep = r <= 3.0 * np.median(r) + 1e-12
        R_X = rotation_from_axes(M[keep], N[keep])
    return R_X, np.asarray(np.degrees(residual(R_X)))
