"""Leave-one-view-out prediction: how well an X predicts a view the solve did not see.

For each view ``i``: solve without it, then predict it with its robot pose as measured: its
corners through ``T_cam_target_i = X^-1 @ A_i^-1 @ Y`` (reprojection, px) and its implied target
pose ``A_i @ X @ B_i`` against Y (target consistency, mm and deg). A closed-form method is rerun
on the other views (Y their robust mean, as :func:`~.methods.run_methods` scores it); the
refinement is re-solved warm from the full solution with one Gauss-Newton step of the problem
without view i's corners (the solution moves little when one view of many leaves, so one step
from it is the re-solve to first order; a low-rank update of the full problem's inverse makes
each step an 18x18 solve).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.methods import check_solution
from registry.core.handeye.model import Camera
from registry.core.handeye.opencv_adapter import Method, solve_ax_xb, solve_ax_xb_y
from registry.core.handeye.projection import Corners, project, transform_points
from registry.core.handeye.refine import Refinement
from registry.core.handeye.residuals import angles_between, batch_inv, robust_mean_T

__all__ = ["Holdout", "holdout_method", "holdout_refined"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Holdout:
    """Leave-one-view-out figures of one candidate X (``name``: a method or ``refined``).

    ``rms_px``: RMS over every held-out corner of its reprojection error; ``consistency_mm`` /
    ``_deg``: mean distance of each held-out view's implied target pose from the Y solved
    without it. ``per_view_sq_px`` (V,): each view's mean squared corner error, px^2 (for
    paired comparisons); ``None`` values where a refit failed.
    """

    name: str
    rms_px: float
    consistency_mm: float
    consistency_deg: float
    per_view_sq_px: tuple[float, ...]
    failed_views: int = 0

    def to_dict(self) -> dict[str, object]:
        return {
            "rms_px": self.rms_px,
            "consistency_mm": self.consistency_mm,
            "consistency_deg": self.consistency_deg,
            "failed_views": self.failed_views,
        }


def _predict_view(
    A_i: Array, B_i: Array, X: Array, Y: Array, camera: Camera, P: Array, uv: Array
) -> tuple[float, float, float]:
    """(mean squared corner error px^2, consistency mm, deg) of one held-out view."""
    B_pred = batch_inv(X[None])[0] @ batch_inv(A_i[None])[0] @ Y
    P_cam = transform_points(B_pred[None], P, np.zeros(len(P), np.intp))
    err2 = np.sum((project(camera.K, camera.dist, P_cam) - uv) ** 2, axis=1)
    Yi = A_i @ X @ B_i
    mm = 1000.0 * float(np.linalg.norm(Yi[:3, 3] - Y[:3, 3]))
    deg = float(np.degrees(angles_between(Yi[:3, :3], Y[:3, :3])[0]))
    return float(np.mean(err2)), mm, deg


def _summarise(
    name: str, rows: list[tuple[float, float, float] | None], n: NDArray[np.intp]
) -> Holdout:
    ok = [(r, k) for r, k in zip(rows, n, strict=True) if r is not None]
    if not ok:
        return Holdout(name, np.inf, np.inf, np.inf, tuple(np.inf for _ in rows), len(rows))
    sq = np.array([r[0] for r, _ in ok])
    counts = np.array([k for _, k in ok], dtype=np.float64)
    return Holdout(
        name,
        float(np.sqrt(np.sum(sq * counts) / np.sum(counts))),
        float(np.mean([r[1] for r, _ in ok])),
        float(np.mean([r[2] for r, _ in ok])),
        tuple(np.inf if r is None else r[0] for r in rows),
        len(rows) - len(ok),
    )


def holdout_method(method: Method, A: Array, B: Array, camera: Camera, corners: Corners) -> Holdout:
    """Leave-one-view-out figures of ``method`` on ``A``, ``B`` (N, 4, 4) with ``corners``
    (``corners.view`` indexing these N views)."""
    scale_m = float(np.median(np.linalg.norm(B[:, :3, 3], axis=1)))
    rows: list[tuple[float, float, float] | None] = []
    n = np.bincount(corners.view, minlength=len(A))[corners.views]
    for i in corners.views:
        keep = np.arange(len(A)) != i
        try:
            if method.robot_world:
                X_raw, _ = solve_ax_xb_y(A[keep], B[keep], method)
            else:
                X_raw = solve_ax_xb(A[keep], B[keep], method)
        except cv2.error:
            rows.append(None)
            continue
        X, _ = check_solution(X_raw)
        if X is None:
            rows.append(None)
            continue
        Y = robust_mean_T(A[keep] @ X @ B[keep], scale_m)
        at = corners.view == i
        rows.append(_predict_view(A[i], B[i], X, Y, camera, corners.P_target[at], corners.uv[at]))
    return _summarise(method.value, rows, n)


def holdout_refined(ref: Refinement, A: Array, B: Array, corners: Corners) -> Holdout:
    """Leave-one-view-out figures of the refinement ``ref`` (its views are ``corners.views``;
    ``A``, ``B`` (N, 4, 4) indexed like ``corners.view``).

    Removing view i's pixel rows changes the (IRLS-weighted) normal matrix ``N`` only in the
    18 columns of X, Y and view i's correction (``S``): ``N' = N - E D E^T``. With ``P = N^-1``
    computed once, ``N'^-1 E = P E (I - D P_SS)^-1``, so each view costs one 18x18 solve
    instead of a full one (the same step, to rounding).
    """
    b = ref.bundle
    J = b.jac(ref.p)
    r = ref.residuals
    w = ref.loss.weights(r, ref.f_scale)
    n = np.bincount(b.view_local, minlength=b.n_views)
    N = np.asarray((J.T @ J.multiply(w[:, None]).tocsr()).toarray())
    try:
        P = np.linalg.inv(N)
    except np.linalg.LinAlgError:
        return _summarise("refined", [None] * len(corners.views), n)
    Jpix = J[: b.m_pix]
    row_view = np.repeat(b.view_local, 2)
    rows: list[tuple[float, float, float] | None] = []
    for k, i in enumerate(corners.views):
        at_rows = np.flatnonzero(row_view == k)
        S = np.concatenate([np.arange(12), 12 + 6 * k + np.arange(6)])
        Ji = np.asarray(Jpix[at_rows][:, S].toarray())
        Jwi = Ji * w[at_rows, None]
        D = Jwi.T @ Ji
        try:
            # The solution is stationary for the full (IRLS-weighted) problem, J^T W r = 0, so
            # removing view i's rows leaves the gradient -Ji^T Wi ri.
            u = np.linalg.solve(np.eye(len(S)) - D @ P[np.ix_(S, S)], Jwi.T @ r[at_rows])
        except np.linalg.LinAlgError:
            rows.append(None)
            continue
        step = np.zeros(len(ref.p))
        step[:12] = P[:12, S] @ u
        X, Y, _, _ = b.state(ref.p + step)
        at = corners.view == i
        rows.append(_predict_view(A[i], B[i], X, Y, b.camera, corners.P_target[at], corners.uv[at]))
    return _summarise("refined", rows, n)
