"""One fiducial check from frames to verdict, pure: what the monitor's check and commissioning call.

The caller (``monitor``) captures the frames, looks up the active calibration set and the
reference, and stores the outcome; everything between is here, so it is tested without a
camera, a database or a clock. Faults never raise out of :func:`check_fiducial`: each becomes a
``failed`` outcome with its :class:`~registry.core.drift.FailureReason`.

The setup follows from the hand-eye's frames: ``T_base_cam`` is eye-to-hand; ``T_flange_cam`` is
eye-in-hand and needs the robot's check pose ``T_base_flange``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.drift import (
    CalibrationVersions,
    CheckOutcome,
    DriftThresholds,
    FailureReason,
    commissioning_problem,
    evaluate_check,
    failed_check,
    uncommissioned_check,
)
from registry.core.fiducial import (
    CorruptFrame,
    FiducialNotFound,
    FrameSizeMismatch,
    MarkerFiducial,
)
from registry.core.fiducial_kinds import Fiducial
from registry.core.fiducial_measurement import (
    FiducialMeasurement,
    FiducialUnstable,
    combine_frame_poses,
    detect_frame_poses,
    measure_fiducial,
    to_base_frame,
)
from registry.core.focal_scale import FocalScale, fit_focal_scale
from registry.core.frames import FramedTransform
from registry.errors import CalibrationError, CalwatchError, InvalidInput

__all__ = [
    "base_from_camera",
    "check_fiducial",
    "failure_for",
    "measure_in_base",
    "measure_with_focal_scale",
]

Array = NDArray[np.float64]


def base_from_camera(
    hand_eye: FramedTransform, T_base_flange: FramedTransform | None
) -> FramedTransform:
    """``T_base_cam`` for eye-to-hand (``hand_eye`` is ``T_base_cam``) or eye-in-hand
    (``T_base_flange @ T_flange_cam``). Raises :class:`InvalidInput` without the robot pose."""
    if (hand_eye.parent, hand_eye.child) == ("base", "cam"):
        return hand_eye
    if (hand_eye.parent, hand_eye.child) == ("flange", "cam"):
        if T_base_flange is None:
            raise InvalidInput("eye-in-hand check without the robot's check pose T_base_flange")
        return T_base_flange @ hand_eye
    raise InvalidInput(f"hand-eye must be T_base_cam or T_flange_cam, got {hand_eye.name}")


def measure_in_base(
    frames: Sequence[NDArray[np.uint8]],
    fiducial: Fiducial,
    camera: CameraModel,
    T_base_cam: FramedTransform,
    prior_base: FramedTransform | None = None,
) -> FiducialMeasurement:
    """``T_base_fid`` with its covariance from ``frames`` of any fiducial kind; ``prior_base``
    (``T_base_fid``, the reference) resolves a marker's IPPE ambiguity and starts a board's
    PnP. Raises the fiducial errors."""
    prior = None if prior_base is None else T_base_cam.inverse() @ prior_base
    m = measure_fiducial(frames, fiducial, camera, prior)
    return to_base_frame(m, T_base_cam)


def measure_with_focal_scale(
    frames: Sequence[NDArray[np.uint8]],
    fiducial: Fiducial,
    camera: CameraModel,
    prior_cam: FramedTransform | None = None,
) -> tuple[FiducialMeasurement, FocalScale]:
    """``T_cam_fid`` with its covariance (as :func:`measure_in_base`, in ``cam``) and the focal
    scale its inlier frames imply (:mod:`registry.core.focal_scale`). ``prior_cam``:
    ``T_cam_fid`` expected. Raises the fiducial errors."""
    poses = detect_frame_poses(frames, fiducial, camera, prior_cam)
    m = combine_frame_poses(poses, camera, anisotropic=isinstance(fiducial, MarkerFiducial))
    used = [p for p, ok in zip(poses, m.inliers, strict=True) if ok]
    return m, fit_focal_scale(used, m.T, camera, m.corner_sigma_px)


def failure_for(exc: CalwatchError) -> CheckOutcome:
    """The ``failed`` outcome of a fault raised while measuring."""
    reason = FailureReason.POSE_NOT_FOUND
    if isinstance(exc, FiducialNotFound):
        reason = FailureReason.FIDUCIAL_NOT_FOUND
    elif isinstance(exc, FrameSizeMismatch):
        reason = FailureReason.FRAME_SIZE_MISMATCH
    elif isinstance(exc, CorruptFrame):
        reason = FailureReason.CORRUPTED_FRAME
    elif isinstance(exc, FiducialUnstable):
        reason = FailureReason.FIDUCIAL_UNSTABLE
    return failed_check(reason, str(exc))


def check_fiducial(
    frames: Sequence[NDArray[np.uint8]],
    fiducial: Fiducial,
    intrinsics: CameraModel | None,
    hand_eye: FramedTransform | None,
    reference: FiducialMeasurement | None,
    reference_set: CalibrationVersions | None,
    active_set: CalibrationVersions | None,
    thresholds: DriftThresholds,
    T_base_flange: FramedTransform | None = None,
) -> tuple[CheckOutcome, FiducialMeasurement | None]:
    """Verdict of one check and the base-frame measurement (``None`` when none was made).

    Order: no intrinsics / no hand-eye -> ``failed``; no reference valid for ``active_set`` ->
    ``uncommissioned`` (never a drift alarm after a recalibration); eye-in-hand without a robot
    pose -> ``failed``; then the frames (``failed`` with the fault's reason) and the drift.
    """
    if intrinsics is None:
        return failed_check(FailureReason.NO_INTRINSICS, "no active intrinsics"), None
    if hand_eye is None or active_set is None:
        return failed_check(FailureReason.NO_HAND_EYE, "no active hand-eye calibration"), None
    problem = commissioning_problem(reference_set, active_set)
    if problem is not None or reference is None:
        return uncommissioned_check(problem or "no fiducial reference"), None
    if hand_eye.parent == "flange" and T_base_flange is None:
        return failed_check(
            FailureReason.NO_ROBOT_POSE, "eye-in-hand check without the robot's check pose"
        ), None
    try:
        T_base_cam = base_from_camera(hand_eye, T_base_flange)
        measured = measure_in_base(frames, fiducial, intrinsics, T_base_cam, reference.T)
    except (FiducialNotFound, CorruptFrame, FrameSizeMismatch, CalibrationError) as exc:
        return failure_for(exc), None
    return evaluate_check(measured, reference, thresholds), measured
