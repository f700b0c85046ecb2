"""A hold-out check of an X: robot poses and target views X was not made from, through X.

Verifies a re-anchored (provisional) X with evidence the fiducial did not give: the robot shows a
target at 2-4 poses (as for a hand-eye calibration), and through X every view implies the same
fixed target pose ``Y`` (``A_i @ X @ B_i``, :mod:`registry.core.handeye.model`) and the target's
corners reproject where they were seen. A camera that moved and an X that was not corrected
make the implied poses disagree by about the move (rotated by the robot's motion between the
poses), which a right X does not.

The expected level is the registered residuals of the last *measured* X (the full calibration
the fiducial reference was measured through: the provisional version's own residuals describe
the fiducial, not the robot): the views pass within :data:`HOLDOUT_FACTOR` times that, with
floors (:data:`FLOOR_MM`, :data:`FLOOR_DEG`, :data:`FLOOR_PX`) so that a near-perfect
calibration does not make the limit a noise test. The provisional X's own 1-sigma is not added:
a re-anchor that is not as good as the calibration it corrects should not be confirmed (on the
virtual cell a 2 mm / 0.5 deg nudge re-anchored shows ~0.05 mm / 0.02 deg / 0.1 px, left
uncorrected ~0.6-1.3 mm / 0.05-0.16 deg / 0.6-1.7 px over three views).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.core.handeye.model import ViewObservation, as_pinhole, robot_side
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.residuals import compute_residuals
from registry.core.mount import Setup
from registry.errors import InvalidInput

__all__ = [
    "FLOOR_DEG",
    "FLOOR_MM",
    "FLOOR_PX",
    "HOLDOUT_FACTOR",
    "MAX_VIEWS",
    "MIN_VIEWS",
    "Expected",
    "HoldoutResult",
    "check_holdout",
]

Array = NDArray[np.float64]

MIN_VIEWS = 2
MAX_VIEWS = 4
HOLDOUT_FACTOR = 3.0
"""Hold-out residuals above this multiple of the expected level fail."""
FLOOR_MM = 0.2
FLOOR_DEG = 0.02
FLOOR_PX = 0.1


@dataclass(frozen=True)
class Expected:
    """What a right X shows: the measured X's consistency (mean, mm and deg) and reprojection
    RMS (px)."""

    consistency_mm: float
    consistency_deg: float
    reprojection_px: float


@dataclass(frozen=True)
class HoldoutResult:
    """Consistency (mean, mm and deg) and reprojection RMS (px) through X over ``views``, the
    limits they were held to, and what disagreed (empty: passed)."""

    views: int
    consistency_mm: float
    consistency_deg: float
    reprojection_px: float | None
    limit_mm: float
    limit_deg: float
    limit_px: float
    problems: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.problems


def check_holdout(
    setup: Setup,
    T_base_flange: Sequence[Array],
    observations: Sequence[ViewObservation | None],
    X: FramedTransform,
    camera: CameraModel,
    expected: Expected,
) -> HoldoutResult:
    """Hold ``X`` to the views: ``T_base_flange`` (4, 4) m per view, ``observations`` the
    target's PnP pose and corners (``None`` where it was not found), ``camera`` the registered
    intrinsics. Raises :class:`InvalidInput` outside ``MIN_VIEWS..MAX_VIEWS`` usable views."""
    used = [(T, o) for T, o in zip(T_base_flange, observations, strict=True) if o is not None]
    if not MIN_VIEWS <= len(used) <= MAX_VIEWS:
        raise InvalidInput(
            f"{len(used)} hold-out view(s) with the target found: expected {MIN_VIEWS} to "
            f"{MAX_VIEWS} (a short check, not a calibration)"
        )
    A = robot_side(setup, np.array([T for T, _ in used]))
    obs = [o for _, o in used]
    B = np.array([o.T_cam_target for o in obs])
    pin, pin_obs = as_pinhole(camera, list(obs))
    corners = pack_corners([o for o in pin_obs if o is not None])
    _, res = compute_residuals(A, B, X.matrix, None, pin, corners)
    limit_mm = HOLDOUT_FACTOR * max(expected.consistency_mm, FLOOR_MM)
    limit_deg = HOLDOUT_FACTOR * max(expected.consistency_deg, FLOOR_DEG)
    limit_px = HOLDOUT_FACTOR * max(expected.reprojection_px, FLOOR_PX)
    problems = []
    if res.consistency_mean_mm > limit_mm:
        problems.append(
            f"the views disagree on the target's position by {res.consistency_mean_mm:.2f} mm "
            f"(mean) through X: expected at most {limit_mm:.2f} mm"
        )
    if res.consistency_mean_deg > limit_deg:
        problems.append(
            f"the views disagree on the target's rotation by {res.consistency_mean_deg:.3f} deg "
            f"(mean) through X: expected at most {limit_deg:.3f} deg"
        )
    rms = res.reprojection_rms_px
    if rms is not None and rms > limit_px:
        problems.append(
            f"the target's corners reproject through X with {rms:.2f} px RMS: expected at most "
            f"{limit_px:.2f} px"
        )
    return HoldoutResult(
        len(used),
        res.consistency_mean_mm,
        res.consistency_mean_deg,
        rms,
        limit_mm,
        limit_deg,
        limit_px,
        problems,
    )
