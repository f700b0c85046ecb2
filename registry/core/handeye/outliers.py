"""Find one or two bad samples (stale or unsynchronised robot poses) by leave-one-out.

For each view, X is solved without it (PARK) and the view's implied target pose ``A_i X B_i``
is compared with the robust mean of the others; a view whose leave-one-out residual stands far
out of the crowd is excluded, and the search repeats on the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.methods import check_solution
from registry.core.handeye.opencv_adapter import Method, solve_ax_xb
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


def _loo_residuals(A: Array, B: Array, scale_m: float) -> Array:
    """(N,) leave-one-out residual (mm, rotation converted at ``scale_m``) of each view."""
    n = len(A)
    out = np.full(n, np.nan)
    for i in range(n):
        keep = np.arange(n) != i
        try:
            X, _ = check_solution(solve_ax_xb(A[keep], B[keep], Method.PARK))
        except cv2.error:
            continue
        if X is None:
            continue
        Y = robust_mean_T(A[keep] @ X @ B[keep], scale_m)
        Yi = A[i] @ X @ B[i]
        d = (
            np.linalg.norm(Yi[:3, 3] - Y[:3, 3])
            + scale_m * angles_between(Y[:3, :3], Yi[:3, :3])[0]
        )
        out[i] = 1000.0 * d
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
