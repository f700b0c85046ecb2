"""Run every OpenCV hand-eye method and validate each result.

A method whose result holds NaN, is not a rotation, or is a reflection (det < 0; PARK does that
on degenerate motion) is reported as failed with the reason and is never selected.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.model import Camera
from registry.core.handeye.opencv_adapter import Method, solve_ax_xb, solve_ax_xb_y
from registry.core.handeye.projection import Corners
from registry.core.handeye.residuals import Residuals, compute_residuals

__all__ = ["MethodSolution", "check_solution", "run_methods"]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

ORTHO_TOL = 1e-5
"""Largest ``|R^T R - I|`` accepted from OpenCV before the result is called failed."""


@dataclass(frozen=True, eq=False)
class MethodSolution:
    """One method's outcome: ``X``, ``Y`` (4, 4) and residuals, or ``failure`` (the reason)."""

    method: Method
    X: Array | None
    Y: Array | None
    residuals: Residuals | None
    failure: str | None

    @property
    def ok(self) -> bool:
        return self.failure is None


def check_solution(X: Array) -> tuple[Array | None, str | None]:
    """``(X re-orthonormalised, None)`` if ``X`` (4, 4) is rigid, else ``(None, why)``."""
    if not np.all(np.isfinite(X)):
        return None, "result contains NaN or infinity"
    R = X[:3, :3]
    det = float(np.linalg.det(R))
    if det < 0:
        return None, f"result is a reflection (det R = {det:.3f})"
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > ORTHO_TOL:
        return None, f"result is not a rotation (|R^T R - I| = {err:.1e})"
    U, _, Vt = np.linalg.svd(R)
    out = X.copy()
    out[:3, :3] = U @ Vt
    return out, None


def run_methods(
    A: Array,
    B: Array,
    camera: Camera | None = None,
    corners: Corners | None = None,
    methods: tuple[Method, ...] = tuple(Method),
) -> list[MethodSolution]:
    """Solve ``A_i X B_i = Y`` with each of ``methods``; residuals for those that succeed.

    ``A``, ``B`` (N, 4, 4) as in :mod:`model`, metres; needs N >= 3 views.
    """
    out: list[MethodSolution] = []
    for method in methods:
        try:
            if method.robot_world:
                X_raw, _ = solve_ax_xb_y(A, B, method)
            else:
                X_raw = solve_ax_xb(A, B, method)
        except cv2.error as exc:
            reason = f"OpenCV raised: {str(exc).strip().splitlines()[-1]}"
            log.info("hand-eye method %s failed: %s", method.value, reason)
            out.append(MethodSolution(method, None, None, None, reason))
            continue
        X, failure = check_solution(X_raw)
        if X is None:
            log.info("hand-eye method %s failed: %s", method.value, failure)
            out.append(MethodSolution(method, None, None, None, failure))
            continue
        # Every method is scored with the same robust-mean Y (the robot-world methods' own Y is
        # not used), so the residuals compare like with like.
        Y, res = compute_residuals(A, B, X, None, camera, corners)
        out.append(MethodSolution(method, X, Y, res, None))
    return out
