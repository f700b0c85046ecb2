"""N frames of the fiducial combined into one measurement with its own uncertainty.

Per-frame poses (:mod:`registry.core.fiducial`) are combined robustly: a frame far from the
robust centre (geometric median of the translations, medoid of the rotations) under its own
covariance is rejected (a misdetection or an IPPE flip), and the inliers are averaged
(translation mean, SciPy's chordal rotation mean). The mean of the inliers, not their median,
is reported, because its covariance is the one predicted below; the median only anchors the
outlier test.

Uncertainty, from the corner noise alone: the corner noise (px) is estimated from the residuals
of the corners about their mean over the inlier frames (the frame-to-frame noise a drift sees,
``M (N - 1)`` degrees of freedom per axis; with one frame, from the PnP reprojection residuals),
in each corner's radial and tangential axes (sub-pixel corners of a square are ~1.6x less noisy
along the diagonal), and propagated through the PnP Jacobian ``J_i`` of each frame with the
sandwich ``Cov_i = A^-1 J_i^T S J_i A^-1``, ``A = J_i^T J_i`` (LM is an unweighted fit), to the
covariance of the mean, ``sum_i Cov_i / N^2``. For Gaussian corner noise this is the
Cramér-Rao bound of the pose (``tests/benchmarks/bench_fiducial.py`` compares the two).

Perturbation convention of every 6x6 covariance here: ``(dtheta, dt)`` with
``R' = exp([dtheta]x) R`` and ``t' = t + dt``: rotation (rad) about the axes of the parent frame
at the fiducial origin, translation (m) of the fiducial origin in the parent frame. It maps to
another parent frame by rotating both blocks (see :func:`to_base_frame`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from registry.core.camera import CameraModel
from registry.core.fiducial import (
    FiducialNotFound,
    FramePose,
    MarkerFiducial,
    check_grey_frame,
    reproject,
    roi_around,
)
from registry.core.fiducial_kinds import (
    Fiducial,
    fiducial_object_points,
    make_fiducial_detector,
    solve_frame_pose,
)
from registry.core.frames import FramedTransform, T_from_R_t, rotation_angle
from registry.errors import CalibrationError, InvalidInput

__all__ = [
    "CornerNoise",
    "FiducialMeasurement",
    "FiducialUnstable",
    "combine_frame_poses",
    "corner_noise",
    "detect_frame_poses",
    "frame_information",
    "geometric_median",
    "mean_pose",
    "measure_fiducial",
    "pose_covariance",
    "pose_jacobian",
    "reject_outlier_frames",
    "to_base_frame",
    "to_base_frame_eye_in_hand",
]

Array = NDArray[np.float64]

OUTLIER_PROBABILITY = 1e-4
"""A frame is rejected when its 6-dof Mahalanobis distance from the robust centre (with the
centre's own noise allowed for by doubling the covariance) exceeds this chi-square tail."""
UNSTABLE_RATIO = 100.0
"""Frame-to-frame scatter of the poses, as a corner variance, beyond this multiple of the variance
the in-frame residuals show (typically 0.4x for a single marker) means the frames disagree."""


class FiducialUnstable(CalibrationError):
    """Fewer than a majority of the frames agree on the fiducial pose."""

    def __init__(self, inliers: int, frames: int) -> None:
        self.inliers = inliers
        self.frames = frames
        super().__init__(
            f"only {inliers} of {frames} frames agree on the fiducial pose: expected a majority "
            "(camera or fiducial moving, misdetections?)"
        )


@dataclass(frozen=True)
class FiducialMeasurement:
    """The fiducial pose from N frames and its uncertainty.

    ``T``: ``T_<parent>_fid`` (``cam`` after :func:`combine_frame_poses`, ``base`` after
    :func:`to_base_frame`). ``cov`` (6, 6): covariance of ``(dtheta rad, dt m)`` of ``T`` in the
    parent frame (module docstring). ``corner_sigma_px``: estimated corner noise per image
    coordinate (RMS of ``corner_sigma_rt_px``, the radial and tangential sigmas); ``dof``: its
    degrees of freedom. ``rms_px``: RMS reprojection error per corner of
    the inlier frames against their own poses. ``inliers``: one flag per input frame.
    """

    T: FramedTransform
    cov: Array = field(repr=False)
    corner_sigma_px: float
    corner_sigma_rt_px: tuple[float, float]
    dof: int
    rms_px: float
    inliers: tuple[bool, ...]

    @property
    def n_frames(self) -> int:
        """Frames used (inliers)."""
        return sum(self.inliers)

    @property
    def translation_sigma_m(self) -> Array:
        """Standard deviations (3,), m, along the principal axes of the translation covariance,
        ascending."""
        return np.asarray(np.sqrt(np.clip(np.linalg.eigvalsh(self.cov[3:, 3:]), 0.0, None)))

    @property
    def rotation_sigma_rad(self) -> Array:
        """Standard deviations (3,), rad, along the principal axes of the rotation covariance,
        ascending."""
        return np.asarray(np.sqrt(np.clip(np.linalg.eigvalsh(self.cov[:3, :3]), 0.0, None)))


def geometric_median(X: Array, iterations: int = 100, tol: float = 1e-12) -> Array:
    """Geometric (spatial) median (D,) of points ``X`` (N, D), Weiszfeld's iteration."""
    y = np.median(X, axis=0)
    for _ in range(iterations):
        d = np.linalg.norm(X - y, axis=1)
        if np.any(d < tol):  # the median sits on a sample: Weiszfeld's fixed point is there
            return np.asarray(X[int(np.argmin(d))], dtype=np.float64)
        w = 1.0 / d
        y_new = (w[:, None] * X).sum(axis=0) / w.sum()
        if np.linalg.norm(y_new - y) < tol:
            return np.asarray(y_new, dtype=np.float64)
        y = y_new
    return y


def pose_jacobian(T_cam_fid: FramedTransform, P_fid: Array, camera: CameraModel) -> Array:
    """Jacobian (2M, 6) of the projections of ``P_fid`` (M, 3) w.r.t. ``(dtheta, dt)`` in ``cam``.

    ``d uv / d p_cam`` (lens distortion included, :meth:`CameraModel.point_jacobian`) comes
    from OpenCV's derivative with respect to ``tvec`` at the camera-frame points;
    ``d p / d(dtheta, dt) = [-[R P]x, I]``.
    """
    RP = P_fid @ T_cam_fid.R.T
    P_cam = RP + T_cam_fid.t
    duv_dp = camera.point_jacobian(P_cam)
    out = np.empty((P_fid.shape[0], 2, 6))
    for j in range(P_fid.shape[0]):
        x, y, z = RP[j]
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        out[j, :, :3] = duv_dp[j] @ (-skew)
        out[j, :, 3:] = duv_dp[j]
    return out.reshape(-1, 6)


def _delta(T: FramedTransform, centre_R: Array, centre_t: Array) -> Array:
    dtheta = Rotation.from_matrix(T.R @ centre_R.T).as_rotvec()
    return np.concatenate([dtheta, T.t - centre_t])


def _info(frame: FramePose, camera: CameraModel) -> Array:
    J = pose_jacobian(frame.T_cam_fid, frame.P_fid, camera)
    return J.T @ J


def combine_frame_poses(
    frames: Sequence[FramePose],
    camera: CameraModel,
    *,
    anisotropic: bool | None = None,
) -> FiducialMeasurement:
    """Robust mean ``T_cam_fid`` of per-frame poses of one static fiducial, with its covariance.

    Four stages, each its own function: :func:`frame_information` (each frame's J^T J, refused
    when the pose is unobservable), :func:`reject_outlier_frames`, :func:`mean_pose` of the
    inliers, :func:`corner_noise` from their scatter, and :func:`pose_covariance`. ``camera``:
    the intrinsics the poses were solved with. ``anisotropic``: model a square marker's corner
    noise along its radial/tangential axes (default: when every frame has 4 points). Raises
    :class:`FiducialUnstable` when fewer than a majority of frames are inliers.
    """
    if not frames:
        raise InvalidInput("no frames to combine: expected at least one fiducial pose")
    infos = frame_information(frames, camera)
    inliers = reject_outlier_frames(frames, infos)
    used = [f for f, ok in zip(frames, inliers, strict=True) if ok]
    square = all(f.P_fid.shape[0] == 4 for f in used) if anisotropic is None else anisotropic
    noise = corner_noise(used, square)
    return FiducialMeasurement(
        mean_pose(used),
        pose_covariance(used, camera, noise),
        float(np.sqrt(np.mean(noise.var_rt))),
        (float(np.sqrt(noise.var_rt[0])), float(np.sqrt(noise.var_rt[1]))),
        noise.dof,
        float(np.sqrt(np.mean([f.rms_px**2 for f in used]))),
        inliers,
    )


def frame_information(frames: Sequence[FramePose], camera: CameraModel) -> list[Array]:
    """Each frame's pose information ``J^T J`` (6, 6), px^2 per unit of (rad, m); raises
    :class:`CalibrationError` when a frame's pose is not observable from its points."""
    infos = [_info(f, camera) for f in frames]
    for info in infos:
        if np.linalg.cond(info) > 1e12:
            raise CalibrationError("fiducial pose is not observable from the detected points")
    return infos


def reject_outlier_frames(frames: Sequence[FramePose], infos: Sequence[Array]) -> tuple[bool, ...]:
    """Which frames are inliers about the robust centre (geometric median of the translations,
    medoid of the rotations); all of them with fewer than 3 frames. Raises
    :class:`FiducialUnstable` when the frames scatter far beyond their in-frame noise (the camera
    or the fiducial moved during the check) or fewer than a majority are inliers."""
    n = len(frames)
    if n < 3:
        return (True,) * n
    t_med = geometric_median(np.array([f.T_cam_fid.t for f in frames]))
    angles = np.array(
        [[rotation_angle(a.T_cam_fid.R.T @ b.T_cam_fid.R) for b in frames] for a in frames]
    )
    R_med = frames[int(np.argmin(angles.sum(axis=1)))].T_cam_fid.R
    rss = np.array([float(np.sum(f.residuals_px**2)) for f in frames])
    dof_frames = np.array([max(2 * f.P_fid.shape[0] - 6, 1) for f in frames])
    raw = np.array(
        [
            float(_delta(f.T_cam_fid, R_med, t_med) @ info @ _delta(f.T_cam_fid, R_med, t_med))
            for f, info in zip(frames, infos, strict=True)
        ]
    )
    # Corner variance (px^2), robustly, two ways: each frame's RSS / sigma^2 is
    # chi-square(2M - 6), and each frame's distance from the centre, delta^T J^T J delta /
    # sigma^2, is ~chi-square(6). The first cannot be inflated by frames that disagree, but
    # is noisy and low for a single marker (its residuals see only 2 of the 8 noise
    # directions); the larger of the two is used, so a frame is rejected only when it is far
    # out under both. Frames scattered far beyond what the in-frame noise explains mean the
    # camera or the fiducial moved during the check.
    var_rss = max(float(np.median(rss / chi2.median(dof_frames))), 1e-8)
    var_scatter = float(np.median(raw)) / chi2.median(6)
    limit = chi2.isf(OUTLIER_PROBABILITY, 6)
    if var_scatter > UNSTABLE_RATIO * var_rss:
        raise FiducialUnstable(int(np.sum(raw / var_rss / 2.0 <= limit)), n)
    var = max(var_rss, var_scatter)
    # The factor 2 allows for the noise of the robust centre itself.
    inliers = tuple(bool(d2 / var / 2.0 <= limit) for d2 in raw)
    if 2 * sum(inliers) <= n:
        raise FiducialUnstable(sum(inliers), n)
    return inliers


def mean_pose(frames: Sequence[FramePose]) -> FramedTransform:
    """``T_cam_fid``: the mean translation and the chordal mean rotation of ``frames``."""
    t_mean = np.mean([f.T_cam_fid.t for f in frames], axis=0)
    R_mean = Rotation.from_matrix(np.array([f.T_cam_fid.R for f in frames])).mean().as_matrix()
    return FramedTransform("cam", "fid", T_from_R_t(R_mean, t_mean))


@dataclass(frozen=True)
class CornerNoise:
    """Corner noise of the frames a pose is combined from: ``var_rt`` (2,) px^2, along each
    corner's radial/tangential axes (``axes``: per frame (M, 2, 2), rows radial, tangential) or
    isotropic (both equal, ``axes`` ``None``); ``dof``: its degrees of freedom (both axes)."""

    var_rt: Array
    dof: int
    axes: list[Array] | None = None


def corner_noise(frames: Sequence[FramePose], anisotropic: bool) -> CornerNoise:
    """The corner noise a drift sees (px), from the frames' scatter (module docstring); raises
    :class:`InvalidInput` when the points leave no residual to estimate it from."""
    n_used = len(frames)
    if n_used >= 2:
        # Frame-to-frame scatter of each corner about its mean over the frames that see it: the
        # noise a drift sees. The static misfit (detector bias not representable by a pose) is
        # common to reference and check and is left out; sum over corners of (frames seeing it
        # - 1) degrees of freedom per axis (M (N - 1) when every frame sees every corner).
        E, dof_axis = _scatter(frames)
    else:
        # One frame: the PnP reprojection residuals (M - 3 per axis; include the static misfit,
        # so conservative).
        E = [frames[0].residuals_px]
        dof_axis = frames[0].P_fid.shape[0] - 3
    if dof_axis <= 0:
        raise InvalidInput(
            f"{sum(f.P_fid.shape[0] for f in frames)} points in {n_used} frame(s) leave no "
            "residual to estimate noise"
        )
    dof = 2 * dof_axis
    if not anisotropic:
        return CornerNoise(np.full(2, sum(float(np.sum(Ei**2)) for Ei in E) / dof), dof)
    # Sub-pixel corners of a square are less noisy along the diagonal (radial) than across it
    # (measured ~1.6x in sd): model each corner's noise in its radial/tangential axes.
    D = [_corner_axes(f.uv) for f in frames]  # each (M, 2, 2): rows radial, tangential
    a = np.concatenate([np.einsum("mkc,mc->mk", Di, Ei) for Di, Ei in zip(D, E, strict=True)])
    return CornerNoise(np.sum(a**2, axis=0) / dof_axis, dof, D)


def pose_covariance(frames: Sequence[FramePose], camera: CameraModel, noise: CornerNoise) -> Array:
    """(6, 6) covariance of the mean pose of ``frames`` (right perturbation, rad and m): each
    frame's least-squares sandwich under ``noise``, averaged over the frames."""
    cov = np.zeros((6, 6))
    for k, f in enumerate(frames):
        m = f.P_fid.shape[0]
        J = pose_jacobian(f.T_cam_fid, f.P_fid, camera).reshape(m, 2, 6)
        A_inv = np.linalg.inv(np.einsum("mki,mkj->ij", J, J))
        if noise.axes is not None:
            D = noise.axes[k]
            S = np.einsum("mak,a,mal->mkl", D, noise.var_rt, D)  # per-corner (2, 2) covariance
        else:
            S = np.broadcast_to(noise.var_rt[0] * np.eye(2), (m, 2, 2))
        meat = np.einsum("mki,mkl,mlj->ij", J, S, J)
        cov += A_inv @ meat @ A_inv  # sandwich: LM is an unweighted least-squares fit
    return cov / len(frames) ** 2


def _scatter(frames: Sequence[FramePose]) -> tuple[list[Array], int]:
    """Each frame's corners (M_i, 2) px minus that corner's mean over the frames that see it,
    and the degrees of freedom per axis (corners seen in one frame only contribute none)."""
    ids = [f.point_ids for f in frames]
    if all(np.array_equal(i, ids[0]) for i in ids):
        uv = np.array([f.uv for f in frames])
        return list(uv - uv.mean(axis=0)), ids[0].size * (len(frames) - 1)
    all_ids = np.unique(np.concatenate(ids))
    total = np.zeros((all_ids.size, 2))
    count = np.zeros(all_ids.size)
    rows = [np.searchsorted(all_ids, i) for i in ids]
    for f, r in zip(frames, rows, strict=True):
        np.add.at(total, r, f.uv)
        np.add.at(count, r, 1.0)
    mean = total / np.maximum(count, 1.0)[:, None]
    E = [f.uv - mean[r] for f, r in zip(frames, rows, strict=True)]
    return E, int(np.sum(np.maximum(count - 1, 0)))


def _corner_axes(uv: Array) -> Array:
    """Unit radial (centre to corner) and tangential axes (M, 2, 2) of square-marker corners."""
    r = uv - uv.mean(axis=0)
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    t = np.stack([-r[:, 1], r[:, 0]], axis=1)
    return np.stack([r, t], axis=1)


def _rotate_cov(cov: Array, R: Array) -> Array:
    B = np.zeros((6, 6))
    B[:3, :3] = R
    B[3:, 3:] = R
    return B @ cov @ B.T


def to_base_frame(
    measurement: FiducialMeasurement, T_base_cam: FramedTransform
) -> FiducialMeasurement:
    """Eye-to-hand: ``T_base_fid = T_base_cam @ T_cam_fid``, the covariance rotated into ``base``.

    The hand-eye ``T_base_cam`` is taken as exact: it is the same in the reference and in every
    check measured through the same calibration set, so its error does not appear as drift.
    """
    T = T_base_cam @ measurement.T
    return FiducialMeasurement(
        T,
        _rotate_cov(measurement.cov, T_base_cam.R),
        measurement.corner_sigma_px,
        measurement.corner_sigma_rt_px,
        measurement.dof,
        measurement.rms_px,
        measurement.inliers,
    )


def to_base_frame_eye_in_hand(
    measurement: FiducialMeasurement,
    T_base_flange: FramedTransform,
    T_flange_cam: FramedTransform,
) -> FiducialMeasurement:
    """Eye-in-hand, through the robot's check pose: ``T_base_flange @ T_flange_cam @ T_cam_fid``.

    Robot repeatability at the check pose is not in the covariance (only the corner noise is).
    """
    return to_base_frame(measurement, T_base_flange @ T_flange_cam)


def _roi_for(
    uv: Array, image_size_wh: tuple[int, int], margin: float = 0.5
) -> tuple[int, int, int, int]:
    side_px = float(np.max(np.ptp(uv, axis=0)))
    return roi_around(uv, image_size_wh, max(margin * side_px, 48.0))


def measure_fiducial(
    frames: Sequence[NDArray[np.uint8]],
    fiducial: Fiducial,
    camera: CameraModel,
    prior: FramedTransform | None = None,
) -> FiducialMeasurement:
    """Detect, solve (:func:`detect_frame_poses`) and combine (:func:`combine_frame_poses`) any
    fiducial kind in grey ``frames``; arguments and errors as :func:`detect_frame_poses`."""
    poses = detect_frame_poses(frames, fiducial, camera, prior)
    return combine_frame_poses(poses, camera, anisotropic=isinstance(fiducial, MarkerFiducial))


def detect_frame_poses(
    frames: Sequence[NDArray[np.uint8]],
    fiducial: Fiducial,
    camera: CameraModel,
    prior: FramedTransform | None = None,
) -> list[FramePose]:
    """Detect and solve any fiducial kind (:mod:`registry.core.fiducial_kinds`) in grey
    ``frames`` (each (H, W) uint8).

    Every frame is validated first (:class:`~registry.core.fiducial.CorruptFrame`,
    :class:`~registry.core.fiducial.FrameSizeMismatch` against ``camera.image_size`` (w, h) px).
    Frames where the fiducial is not found (for a board: fewer points than its minimum-points
    rule) are skipped while a majority still has it; otherwise
    :class:`~registry.core.fiducial.FiducialNotFound` is raised. ``prior``: ``T_cam_fid`` (the
    reference mapped into the camera) resolves a single marker's IPPE ambiguity and starts a
    board's PnP. The fiducial is searched in a window around where the prior (or else the first
    frame) puts it, then in the whole frame if it is not there.
    """
    image_size_wh = camera.image_size
    if not frames:
        raise InvalidInput("no frames: expected at least one frame per check")
    for image in frames:
        check_grey_frame(image, image_size_wh)
    detect = make_fiducial_detector(fiducial)
    # A board's points are its inner corners: its outer squares and markers (which must be seen
    # whole, with their quiet zone) lie up to 1.5 squares beyond them.
    margin = 0.5 if isinstance(fiducial, MarkerFiducial) else 1.0
    roi = None
    if prior is not None:
        # Search where the reference puts the fiducial (a nudge moves it by a few pixels; a
        # bigger move falls back to the whole frame), with a margin of half its size.
        _, P_all = fiducial_object_points(fiducial)
        roi = _roi_for(reproject(prior, P_all, camera), image_size_wh, margin)
    poses: list[FramePose] = []
    missing: FiducialNotFound | None = None
    for image in frames:
        try:
            pts = detect(image, roi)
        except FiducialNotFound as exc:
            missing = exc
            continue
        poses.append(solve_frame_pose(fiducial, pts, camera, prior))
        if roi is None:  # no reference: search the later frames where the first one found it
            roi = _roi_for(pts.uv, image_size_wh, margin)
    if missing is not None and 2 * len(poses) <= len(frames):
        raise missing
    return poses
