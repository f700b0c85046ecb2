"""Acceptance gates: residual thresholds an artefact must meet to be activated.

Defaults are the field's rules of thumb (DESIGN §3): reprojection RMS < 0.3 px good, < 0.5 px
acceptable; hand-eye fixed-target consistency (mean) < 1 mm good, 1–3 mm usable, > 3 mm suspect
(rejected); rotation consistency > 1.5° rejected (ROS-Industrial's hand-eye acceptance uses
1.5°). Grasp and fiducial-reference artefacts have no gate unless one is configured.

An imported artefact whose residuals nobody measured (:class:`~registry.artefacts.Unmeasured`)
has its own outcome, ``imported-unmeasured``: it passes (it is usable and activates) but it is
never graded good or acceptable, and ``status``, ``show`` and the pick log flag it until a
measured version replaces it or a fiducial commissioning measures through it.
"""

from __future__ import annotations

from enum import StrEnum

from pydantic import BaseModel, ConfigDict, Field

from registry.artefacts import (
    Artefact,
    FiducialReferenceResiduals,
    GraspResiduals,
    HandEyeResiduals,
    IntrinsicsResiduals,
    Unmeasured,
)
from registry.errors import MissingResiduals

__all__ = [
    "GateReport",
    "GateThresholds",
    "Grade",
    "evaluate_gates",
    "grade_hand_eye",
    "grade_intrinsics",
]


class Grade(StrEnum):
    GOOD = "good"
    ACCEPTABLE = "acceptable"
    IMPORTED_UNMEASURED = "imported-unmeasured"
    """Usable but unmeasured: imported from another tool without residuals."""
    REJECTED = "rejected"


class GateThresholds(BaseModel):
    """Configurable limits (TOML ``[registry]``, env ``CALWATCH_REGISTRY_<NAME>``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    intrinsics_rms_good_px: float = Field(0.3, gt=0)
    intrinsics_rms_max_px: float = Field(0.5, gt=0)
    hand_eye_consistency_good_mm: float = Field(1.0, gt=0)
    hand_eye_consistency_max_mm: float = Field(3.0, gt=0)
    hand_eye_consistency_max_deg: float = Field(1.5, gt=0)
    grasp_error_max_mm: float | None = Field(None, gt=0)
    fiducial_noise_max_mm: float | None = Field(None, gt=0)


class GateReport(BaseModel):
    model_config = ConfigDict(frozen=True)
    grade: Grade
    failures: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return not self.failures


def _over(name: str, value: float, limit: float | None, unit: str) -> list[str]:
    if limit is not None and value > limit:
        return [f"{name} {value:.3g} {unit} > {limit:g} {unit}"]
    return []


def _report(fails: list[str], good: bool) -> GateReport:
    if fails:
        return GateReport(grade=Grade.REJECTED, failures=tuple(fails))
    return GateReport(grade=Grade.GOOD if good else Grade.ACCEPTABLE)


def grade_intrinsics(rms_px: float, limits: GateThresholds) -> GateReport:
    """The gate outcome of an intrinsics solve with reprojection RMS ``rms_px``."""
    fails = _over("rms_px", rms_px, limits.intrinsics_rms_max_px, "px")
    return _report(fails, rms_px < limits.intrinsics_rms_good_px)


def grade_hand_eye(
    consistency_mean_mm: float, consistency_mean_deg: float, limits: GateThresholds
) -> GateReport:
    """The gate outcome of a hand-eye solve with these fixed-target consistencies (mean)."""
    fails = _over(
        "consistency_mean_mm", consistency_mean_mm, limits.hand_eye_consistency_max_mm, "mm"
    )
    fails += _over(
        "consistency_mean_deg", consistency_mean_deg, limits.hand_eye_consistency_max_deg, "deg"
    )
    return _report(fails, consistency_mean_mm < limits.hand_eye_consistency_good_mm)


def evaluate_gates(artefact: Artefact, limits: GateThresholds) -> GateReport:
    """Grade ``artefact``'s residuals; raise :class:`MissingResiduals` if it has none."""
    res = artefact.residuals
    if res is None:
        raise MissingResiduals(artefact.key.kind.value, ["residuals"])
    if isinstance(res, Unmeasured):
        return GateReport(grade=Grade.IMPORTED_UNMEASURED)
    if isinstance(res, IntrinsicsResiduals):
        return grade_intrinsics(res.rms_px, limits)
    if isinstance(res, HandEyeResiduals):
        return grade_hand_eye(res.consistency_mean_mm, res.consistency_mean_deg, limits)
    fails: list[str] = []
    if isinstance(res, GraspResiduals):
        fails += _over("error_mm", res.error_mm, limits.grasp_error_max_mm, "mm")
    elif isinstance(res, FiducialReferenceResiduals):
        fails += _over(
            "noise_translation_mm", res.noise_translation_mm, limits.fiducial_noise_max_mm, "mm"
        )
    return _report(fails, True)
