"""Camera intrinsics from target views: OpenCV's calibrateCamera with measured residuals.

A solve reports what an integrator needs to trust it: RMS and per-view reprojection errors (px),
the views used and rejected (and why), the image coverage of the detected corners, the standard
deviations of the intrinsics, and a verdict from the field's thresholds. Outlier views are
rejected conservatively (far above the median view and above an absolute floor, one pass), and
the solution without rejection is reported beside the one with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.intrinsics_covariance import calibration_covariance
from registry.errors import CalibrationError, InvalidInput

__all__ = [
    "IntrinsicsQuality",
    "IntrinsicsSolution",
    "RejectedView",
    "ViewPoints",
    "coverage_of",
    "solve_intrinsics",
]

GOOD_RMS_PX = 0.3
ACCEPTABLE_RMS_PX = 0.5
MIN_VIEWS = 3
MIN_POINTS_PER_VIEW = 6
OUTLIER_FACTOR = 4.0
"""A view is an outlier when its RMS exceeds this many times the median view's ..."""
OUTLIER_FLOOR_PX = 1.5
"""... and this absolute floor (px): a 1 px view in a 0.2 px set is kept, a 3 px one is not."""
COVERAGE_GRID = (8, 6)
POOR_COVERAGE = 0.5


class IntrinsicsQuality(StrEnum):
    """Verdict from the RMS reprojection error: < 0.3 px good, < 0.5 px acceptable."""

    GOOD = "good"
    ACCEPTABLE = "acceptable"
    POOR = "poor"

    @classmethod
    def of(cls, rms_px: float) -> IntrinsicsQuality:
        if rms_px < GOOD_RMS_PX:
            return cls.GOOD
        return cls.ACCEPTABLE if rms_px < ACCEPTABLE_RMS_PX else cls.POOR


@dataclass(frozen=True)
class ViewPoints:
    """One view's correspondences: ``object_points`` (N, 3) m in the target frame and
    ``image_points`` (N, 2) px; ``name`` identifies the image in reports."""

    name: str
    object_points: NDArray[np.float64]
    image_points: NDArray[np.float64]


@dataclass(frozen=True)
class RejectedView:
    name: str
    reason: str


@dataclass(frozen=True)
class IntrinsicsSolution:
    """A calibration and its residuals.

    ``K`` (3, 3) px; ``distortion`` (n,) in OpenCV's order for ``model``; ``image_size`` (w, h)
    px; ``per_view_rms_px`` by view name (views used); ``K_std`` = standard deviations of
    (fx, fy, cx, cy) px (radtan models; NaN for fisheye); ``T_cam_target`` per view used;
    ``image_points`` (N, 2) px and ``residuals_px`` (N, 2) px (projected - observed) per view;
    ``covariance`` (4 + n, 4 + n): the full covariance of ``(fx, fy, cx, cy, distortion...)``
    (:mod:`~registry.core.intrinsics_covariance`; None when the views do not determine it);
    ``without_rejection`` is the solve on all usable views when any view was rejected.
    """

    K: NDArray[np.float64]
    distortion: NDArray[np.float64]
    model: DistortionModel
    image_size: tuple[int, int]
    rms_px: float
    per_view_rms_px: dict[str, float]
    views_used: tuple[str, ...]
    views_rejected: tuple[RejectedView, ...]
    coverage: float
    K_std: NDArray[np.float64]
    T_cam_target: dict[str, FramedTransform]
    image_points: dict[str, NDArray[np.float64]] = field(default_factory=dict, repr=False)
    residuals_px: dict[str, NDArray[np.float64]] = field(default_factory=dict, repr=False)
    covariance: NDArray[np.float64] | None = field(default=None, repr=False)
    warnings: tuple[str, ...] = ()
    without_rejection: IntrinsicsSolution | None = field(default=None, repr=False)

    @property
    def quality(self) -> IntrinsicsQuality:
        return IntrinsicsQuality.of(self.rms_px)


def coverage_of(views: Sequence[ViewPoints], image_size: tuple[int, int]) -> float:
    """Fraction of the cells of an 8x6 grid over the image that hold at least one corner."""
    w, h = image_size
    gx, gy = COVERAGE_GRID
    hit = np.zeros((gy, gx), dtype=bool)
    for v in views:
        ix = np.clip((v.image_points[:, 0] / w * gx).astype(int), 0, gx - 1)
        iy = np.clip((v.image_points[:, 1] / h * gy).astype(int), 0, gy - 1)
        hit[iy, ix] = True
    return float(hit.mean())


def _flags(model: DistortionModel, fix_aspect_ratio: bool) -> int:
    if model.is_fisheye:
        return int(cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW)
    flags = {
        DistortionModel.RADTAN5: 0,
        DistortionModel.RADTAN8: cv2.CALIB_RATIONAL_MODEL,
        DistortionModel.RADTAN12: cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL,
        DistortionModel.RADTAN14: cv2.CALIB_RATIONAL_MODEL
        | cv2.CALIB_THIN_PRISM_MODEL
        | cv2.CALIB_TILTED_MODEL,
    }[model]
    return int(flags | (cv2.CALIB_FIX_ASPECT_RATIO if fix_aspect_ratio else 0))


def _calibrate(
    views: Sequence[ViewPoints], size: tuple[int, int], model: DistortionModel, fix_aspect: bool
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], list[NDArray[np.float64]], NDArray[np.float64]
]:
    obj = [v.object_points.reshape(-1, 1, 3).astype(np.float64) for v in views]
    img = [v.image_points.reshape(-1, 1, 2).astype(np.float64) for v in views]
    flags = _flags(model, fix_aspect)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        if model is DistortionModel.FISHEYE:
            _, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
                obj, img, size, np.eye(3), np.zeros(4), flags=flags, criteria=criteria
            )
            std = np.full(4, np.nan)
        else:
            K0 = np.eye(3)  # with FIX_ASPECT_RATIO OpenCV keeps fx/fy of the initial guess: 1
            out = cv2.calibrateCameraExtended(
                [o.astype(np.float32) for o in obj],
                [i.astype(np.float32) for i in img],
                size,
                K0,
                np.zeros(model.n_coefficients),
                flags=flags,
                criteria=criteria,
            )
            _, K, D, rvecs, tvecs, std_intr = out[:6]
            std = np.asarray(std_intr, dtype=np.float64).reshape(-1)[:4].copy()
            if fix_aspect:  # fx is tied to fy, not a free parameter: it inherits fy's sigma
                std[0] = std[1] * K[0, 0] / K[1, 1]
    except cv2.error as exc:
        raise CalibrationError(f"OpenCV calibration failed: {exc.err}") from exc
    poses = [
        T_from_R_t(cv2.Rodrigues(np.asarray(r, dtype=np.float64))[0], np.asarray(t).reshape(3))
        for r, t in zip(rvecs, tvecs, strict=True)
    ]
    # OpenCV returns 14 coefficients for the rational models, those beyond the model fixed at 0
    D = np.asarray(D, np.float64).reshape(-1)[: model.n_coefficients]
    return np.asarray(K, np.float64), D, poses, std


def _project(
    P: NDArray[np.float64],
    T: NDArray[np.float64],
    K: NDArray[np.float64],
    D: NDArray[np.float64],
    model: DistortionModel,
) -> NDArray[np.float64]:
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    tvec = np.ascontiguousarray(T[:3, 3]).reshape(3, 1)
    if model is DistortionModel.FISHEYE:
        uv, _ = cv2.fisheye.projectPoints(P.reshape(-1, 1, 3), rvec, tvec, K, D)
    else:
        uv, _ = cv2.projectPoints(P.reshape(-1, 1, 3), rvec, tvec, K, D)
    return np.asarray(uv, dtype=np.float64).reshape(-1, 2)


def _solve_once(
    views: Sequence[ViewPoints], size: tuple[int, int], model: DistortionModel, fix_aspect: bool
) -> IntrinsicsSolution:
    K, D, poses, std = _calibrate(views, size, model, fix_aspect)
    per_view: dict[str, float] = {}
    residuals: dict[str, NDArray[np.float64]] = {}
    sq_sum, n_sum = 0.0, 0
    for v, T in zip(views, poses, strict=True):
        r = _project(v.object_points, T, K, D, model) - v.image_points
        residuals[v.name] = r
        sq = float(np.sum(r**2))
        per_view[v.name] = float(np.sqrt(sq / len(r)))
        sq_sum, n_sum = sq_sum + sq, n_sum + len(r)
    try:
        cov: NDArray[np.float64] | None = calibration_covariance(
            [v.object_points for v in views],
            [v.image_points for v in views],
            poses,
            K,
            D,
            model,
            fix_aspect_ratio=fix_aspect,
        )
    except CalibrationError:
        cov = None
    if cov is not None and not np.all(np.isfinite(std)):  # fisheye: OpenCV gives none
        std = np.sqrt(np.maximum(np.diag(cov)[:4], 0.0))
    return IntrinsicsSolution(
        K=K,
        distortion=D,
        model=model,
        image_size=size,
        rms_px=float(np.sqrt(sq_sum / n_sum)),
        per_view_rms_px=per_view,
        views_used=tuple(v.name for v in views),
        views_rejected=(),
        coverage=coverage_of(views, size),
        K_std=std,
        T_cam_target={
            v.name: FramedTransform("cam", "target", T) for v, T in zip(views, poses, strict=True)
        },
        image_points={v.name: v.image_points for v in views},
        residuals_px=residuals,
        covariance=cov,
    )


def _check_views(views: Sequence[ViewPoints]) -> None:
    names = [v.name for v in views]
    if len(set(names)) != len(names):
        raise InvalidInput("view names must be unique")
    for v in views:
        if v.object_points.ndim != 2 or v.object_points.shape[1] != 3:
            raise InvalidInput(
                f"view {v.name!r}: object_points shape {v.object_points.shape}, expected (N, 3)"
            )
        if v.image_points.shape != (len(v.object_points), 2):
            raise InvalidInput(
                f"view {v.name!r}: image_points shape {v.image_points.shape}, "
                f"expected ({len(v.object_points)}, 2)"
            )


def solve_intrinsics(
    views: Sequence[ViewPoints],
    image_size: tuple[int, int],
    *,
    model: DistortionModel = DistortionModel.RADTAN5,
    fix_aspect_ratio: bool = False,
    reject_outliers: bool = True,
) -> IntrinsicsSolution:
    """Calibrate from ``views`` of a planar target in images of ``image_size`` (w, h) px.

    Views with fewer than 6 points are rejected as weak. Raises :class:`CalibrationError` when
    fewer than 3 usable views remain or OpenCV fails.
    """
    _check_views(views)
    weak = [
        RejectedView(v.name, f"weak view: {len(v.object_points)} points (< {MIN_POINTS_PER_VIEW})")
        for v in views
        if len(v.object_points) < MIN_POINTS_PER_VIEW
    ]
    usable = [v for v in views if len(v.object_points) >= MIN_POINTS_PER_VIEW]
    if len(usable) < MIN_VIEWS:
        raise CalibrationError(
            f"only {len(usable)} usable views of {len(views)}: at least {MIN_VIEWS} are needed"
        )
    first = _solve_once(usable, image_size, model, fix_aspect_ratio)
    result, outliers = first, []
    if reject_outliers:
        median = float(np.median(list(first.per_view_rms_px.values())))
        limit = max(OUTLIER_FACTOR * median, OUTLIER_FLOOR_PX)
        outliers = [
            RejectedView(
                name, f"outlier: {rms:.2f} px RMS > {limit:.2f} px ({OUTLIER_FACTOR:g}x median)"
            )
            for name, rms in first.per_view_rms_px.items()
            if rms > limit
        ]
        kept = [v for v in usable if v.name not in {o.name for o in outliers}]
        if outliers and len(kept) >= MIN_VIEWS:
            result = _solve_once(kept, image_size, model, fix_aspect_ratio)
        else:
            outliers = []
    warnings = []
    if result.coverage < POOR_COVERAGE:
        warnings.append(
            f"poor image coverage: corners in {result.coverage:.0%} of an "
            f"{COVERAGE_GRID[0]}x{COVERAGE_GRID[1]} grid; add views near the image edges"
        )
    if weak:
        warnings.append(f"{len(weak)} weak view(s) dropped: " + ", ".join(v.name for v in weak))
    if result.covariance is None:
        warnings.append(
            "the views do not determine the intrinsics' covariance (too few corners for the "
            "parameters, or a degenerate geometry): stored without one"
        )
    return IntrinsicsSolution(
        **{
            **result.__dict__,
            "views_rejected": tuple(weak + outliers),
            "warnings": tuple(warnings),
            "without_rejection": first if outliers else None,
        }
    )
