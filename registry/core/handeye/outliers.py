"""Find one or two bad samples (stale or unsynchronised robot poses) by leave-one-out.

For each view, X is solved without it (Park and Martin's linear method) and the view's implied
target pose ``A_i X B_i`` is compared with the robust mean of the others; a view whose
leave-one-out residual stands far out of the crowd is excluded, and the search repeats on the
rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.motion import pairs, relative_motions, rotvecs
from registry.core.handeye.residuals import angles_between, robust_mean_T

__all__ = ["Outlier", "find_outliers"]

Array = NDArray[np.float64]

Z_LIMIT = 6.0
"""Leave-one-out residual, in robust sigmas of all residuals, above which a view is an outlier."""
RATIO_LIMIT = 4.0
"""... and at least this many times the median residual (guards tiny-noise data)."""
MIN_VIEWS = 6


@dataclass(frozen=True)
class Outlier:
    """View ``index`` (into the arrays given) with its leave-one-out residual and robust z."""

    index: int
    residual_mm: float
    z: float


def _kabsch(H: Array) -> Array:
    """R (3, 3) maximising ``trace(R H)`` for ``H = sum b a^T`` (so ``a ~ R b``)."""
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(Vt.T @ U.T)))])
    return np.asarray(Vt.T @ D @ U.T)


def _loo_residuals(A: Array, B: Array, scale_m: float) -> Array:
    """(N,) leave-one-out residual (mm, rotation converted at ``scale_m``) of each view.

    X without view ``i`` is Park and Martin's linear solution over the pairs not involving
    ``i``: R_X by Kabsch on the rotation vectors of the relative motions, t_X by least squares
    on ``(R_M - I) t_X = R_X t_N - t_M``. Pair sums are formed once and the pairs of ``i``
    subtracted, so the whole leave-one-out costs about one solve.
    """
    n = len(A)
    pi, pj = pairs(n)
    M, N = relative_motions(A, B)
    a, b = rotvecs(M), rotvecs(N)
    w = (np.linalg.norm(a, axis=1) > np.radians(1.0)).astype(np.float64)
    if w.sum() < 2:
        w[:] = 1.0
    Hp = w[:, None, None] * np.einsum("pi,pj->pij", b, a)
    H_all = Hp.sum(axis=0)
    C = M[:, :3, :3] - np.eye(3)
    CtC = np.einsum("pki,pkj->pij", C, C)
    out = np.full(n, np.nan)
    for i in range(n):
        mine = (pi == i) | (pj == i)
        R_X = _kabsch(H_all - Hp[mine].sum(axis=0))
        d = N[:, :3, 3] @ R_X.T - M[:, :3, 3]
        keep = ~mine
        lhs = CtC[keep].sum(axis=0)
        rhs = np.einsum("pki,pk->i", C[keep], d[keep])
        try:
            t_X = np.linalg.solve(lhs, rhs)
        except np.linalg.LinAlgError:
            continue
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = R_X, t_X
        others = np.arange(n) != i
        Y = robust_mean_T(A[others] @ X @ B[others], scale_m)
        Yi = A[i] @ X @ B[i]
        d_i = (
            np.linalg.norm(Yi[:3, 3] - Y[:3, 3])
            + scale_m * angles_between(Y[:3, :3], Yi[:3, :3])[0]
        )
        out[i] = 1000.0 * d_i
    return out


def find_outliers(A: Array, B: Array, max_outliers: int) -> list[Outlier]:
    """Up to ``max_outliers`` outlying views of ``A``, ``B`` (N, 4, 4), worst first.

    Indices refer to the given arrays. Needs at least ``MIN_VIEWS`` views left.
    """
    scale_m = float(np.median(np.linalg.norm(B[:, :3, 3], axis=1)))
    remaining = np.arange(len(A))
    found: list[Outlier] = []
    while len(found) < max_outliers and len(remaining) > MIN_VIEWS:
        r = _loo_residuals(A[remaining], B[remaining], scale_m)
        if not np.all(np.isfinite(r)):
            break
        med = float(np.median(r))
        sigma = 1.4826 * float(np.median(np.abs(r - med))) or 1e-12
        k = int(np.argmax(r))
        z = (r[k] - med) / sigma
        if z < Z_LIMIT or r[k] < RATIO_LIMIT * med:
            break
        found.append(Outlier(int(remaining[k]), float(r[k]), float(z)))
        remaining = np.delete(remaining, k)
    return found
