"""Error budget: what the calibration chain costs at the part, as a quoted tolerance.

Each contribution is turned into a per-axis 1-sigma lateral error at the working distance ``D``
and the contributions are combined in quadrature (independent sources); the quote is 3 sigma.

- intrinsics: the RMS reprojection error ``e`` (px, per 2-D point) is ``e / sqrt(2)`` px per
  axis, ``D / f`` metres per pixel at distance ``D``;
- hand-eye rotation: the fixed-target consistency mean angle ``a`` is the mean of a 3-D angle,
  about 1.6 sigma per axis (the mean of a chi distribution with 3 degrees of freedom), and
  acts as ``D * tan(a)`` at the part (0.3 deg at 500 mm is 2.6 mm);
- hand-eye translation: the consistency mean distance, also a 3-D mean (/ 1.6);
- robot repeatability: ISO 9283 RP is about 3 sigma (/ 3);
- pose estimation: given by the caller as 1 sigma.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from registry.errors import InvalidInput

__all__ = ["Budget", "BudgetTerm", "error_budget"]

CHI3_MEAN = 1.5958
"""Mean of a chi distribution with 3 degrees of freedom: mean 3-D error / per-axis sigma."""


@dataclass(frozen=True)
class BudgetTerm:
    """One contribution: its 1-sigma per-axis lateral error at the working distance, metres."""

    name: str
    sigma_m: float
    basis: str


@dataclass(frozen=True)
class Budget:
    """The combined budget at ``distance_m``: ``sigma_m`` 1-sigma, quoted as ``tolerance_m``
    (3 sigma)."""

    distance_m: float
    terms: tuple[BudgetTerm, ...]

    @property
    def sigma_m(self) -> float:
        return float(np.sqrt(sum(t.sigma_m**2 for t in self.terms)))

    @property
    def tolerance_m(self) -> float:
        return 3.0 * self.sigma_m

    def quote(self) -> str:
        return (
            f"±{self.tolerance_m * 1e3:.1f} mm, 3σ, at {self.distance_m * 1e3:.0f} mm "
            f"(1σ {self.sigma_m * 1e3:.2f} mm per axis)"
        )


def _check(name: str, value: float, positive: bool = False) -> float:
    if not np.isfinite(value) or value < 0 or (positive and value == 0):
        raise InvalidInput(
            f"{name} = {value!r}: expected a finite value {'> 0' if positive else '>= 0'}"
        )
    return float(value)


def error_budget(
    *,
    distance_m: float,
    focal_px: float,
    reprojection_rms_px: float,
    hand_eye_rotation_deg: float,
    hand_eye_translation_mm: float,
    robot_repeatability_mm: float = 0.0,
    pose_error_mm: float = 0.0,
) -> Budget:
    """The budget of one camera's calibration chain at ``distance_m`` (see the module docstring)."""
    D = _check("distance_m", distance_m, positive=True)
    f = _check("focal_px", focal_px, positive=True)
    terms = [
        BudgetTerm(
            "intrinsics",
            _check("reprojection_rms_px", reprojection_rms_px) / np.sqrt(2) * D / f,
            f"{reprojection_rms_px:.3f} px RMS at f = {f:.0f} px",
        ),
        BudgetTerm(
            "hand-eye rotation",
            D
            * np.tan(np.radians(_check("hand_eye_rotation_deg", hand_eye_rotation_deg)))
            / CHI3_MEAN,
            f"{hand_eye_rotation_deg:.3f} deg mean consistency",
        ),
        BudgetTerm(
            "hand-eye translation",
            _check("hand_eye_translation_mm", hand_eye_translation_mm) / 1e3 / CHI3_MEAN,
            f"{hand_eye_translation_mm:.2f} mm mean consistency",
        ),
        BudgetTerm(
            "robot repeatability",
            _check("robot_repeatability_mm", robot_repeatability_mm) / 1e3 / 3.0,
            f"RP {robot_repeatability_mm:.3f} mm (ISO 9283, ~3σ)",
        ),
        BudgetTerm(
            "pose estimation",
            _check("pose_error_mm", pose_error_mm) / 1e3,
            f"{pose_error_mm:.3f} mm (1σ, given)",
        ),
    ]
    return Budget(D, tuple(terms))
