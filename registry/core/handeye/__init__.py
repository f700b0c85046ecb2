"""Hand-eye calibration: every OpenCV method, a bundle-adjustment refinement with a robot-pose
prior, measured residuals, and diagnostics that name the classic failures.

Entry point: :func:`solve_hand_eye`. X is ``T_flange_cam`` (eye-in-hand) or ``T_base_cam``
(eye-to-hand); the OpenCV naming is translated in :mod:`.opencv_adapter` only.
"""

from registry.core.handeye.diagnostics import Code, Diagnostic, Severity
from registry.core.handeye.model import Camera, RobotNoise, Setup, ViewObservation
from registry.core.handeye.observe import observation_from_corners
from registry.core.handeye.opencv_adapter import Method
from registry.core.handeye.readings import alternative_readings
from registry.core.handeye.refine import Loss
from registry.core.handeye.residuals import Residuals
from registry.core.handeye.result import (
    HandEyeResult,
    MethodResult,
    RefinementSummary,
    RejectedSample,
    Selection,
)
from registry.core.handeye.solve import solve_hand_eye

__all__ = [
    "Camera",
    "Code",
    "Diagnostic",
    "HandEyeResult",
    "Loss",
    "Method",
    "MethodResult",
    "RefinementSummary",
    "RejectedSample",
    "Residuals",
    "RobotNoise",
    "Selection",
    "Setup",
    "Severity",
    "ViewObservation",
    "alternative_readings",
    "observation_from_corners",
    "solve_hand_eye",
]
