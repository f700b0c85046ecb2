"""The residuals of each artefact kind (measured when the artefact was made), and the
:class:`Unmeasured` record of an imported artefact whose residuals nobody measured.

Re-exported by :mod:`registry.artefacts`, which is where callers import them from.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    Discriminator,
    Field,
    SerializerFunctionWrapHandler,
    Tag,
    model_serializer,
    model_validator,
)

from registry.model_base import FROZEN, TOKEN, ArtefactKind, Count, GraspSource, NonNeg, omit_none

__all__ = [
    "AnyResiduals",
    "FiducialReferenceResiduals",
    "GraspResiduals",
    "HandEyeResiduals",
    "IntrinsicsResiduals",
    "Residuals",
    "Unmeasured",
]


class IntrinsicsResiduals(BaseModel):
    """RMS and per-view reprojection error (px), views used/rejected, image coverage (0..1)."""

    model_config = FROZEN
    kind: Literal[ArtefactKind.INTRINSICS] = ArtefactKind.INTRINSICS
    rms_px: NonNeg = Field(description="RMS reprojection error over all views, px")
    per_view_px: tuple[NonNeg, ...] = Field((), description="RMS per view, px")
    views_used: Count = Field(description="views in the final solve")
    views_rejected: Count = Field(0, description="views rejected as outliers")
    coverage: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        description="fraction of the image covered by detected points, 0..1"
    )
    covariance: tuple[tuple[float, ...], ...] | None = Field(
        None,
        description="covariance of (fx, fy, cx, cy, distortion...) as calibrated, row-major "
        "(px^2 for K, unitless for the coefficients); absent when not computed",
    )

    @model_validator(mode="after")
    def _covariance_shape(self) -> IntrinsicsResiduals:
        if self.covariance is not None:
            C = np.array(self.covariance, dtype=np.float64)
            n = len(C)
            if (
                C.shape != (n, n)
                or n < 4
                or not np.allclose(C, C.T, rtol=1e-9, atol=0.0)
                or np.any(np.diag(C) < 0)
            ):
                raise ValueError(
                    f"intrinsics covariance must be a symmetric (4 + n) x (4 + n) matrix with a "
                    f"non-negative diagonal, got shape {C.shape}"
                )
        return self

    @model_serializer(mode="wrap")
    def _omit_absent(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return omit_none(handler(self), ("covariance",))


_HAND_EYE_ADDED = (
    "x_sigma_bound_mm",
    "x_sigma_bound_deg",
    "x_sigma_intrinsics_mm",
    "x_sigma_intrinsics_deg",
    "intrinsics_covariance",
)
"""Hand-eye residual fields added after artefacts were registered: left out when absent."""


class HandEyeResiduals(BaseModel):
    """Fixed-target consistency, reprojection, method agreement, data diversity, method choice."""

    model_config = FROZEN
    kind: Literal[ArtefactKind.HAND_EYE] = ArtefactKind.HAND_EYE
    consistency_mean_mm: NonNeg = Field(description="fixed-target position spread, mean, mm")
    consistency_max_mm: NonNeg = Field(description="fixed-target position spread, max, mm")
    consistency_mean_deg: NonNeg = Field(description="fixed-target rotation spread, mean, deg")
    consistency_max_deg: NonNeg = Field(description="fixed-target rotation spread, max, deg")
    reprojection_rms_px: NonNeg = Field(description="target reprojection RMS through X, px")
    method_spread_mm: NonNeg = Field(description="largest distance between solver methods, mm")
    method_spread_deg: NonNeg = Field(description="largest angle between solver methods, deg")
    rotation_diversity: NonNeg = Field(
        description="smallest eigenvalue share of the relative rotation axes (0: one axis)"
    )
    poses_used: Count = Field(description="robot poses in the final solve")
    poses_rejected: Count = Field(0, description="poses rejected (stale, outlier)")
    method: str = Field(description="the solver method chosen (e.g. park, horaud, refined)")
    method_reason: str = Field(description="why it was chosen, from observable evidence")
    x_sigma_mm: NonNeg | None = Field(
        None,
        description="predicted 1-sigma of X's translation, largest axis, mm (refined X only)",
    )
    x_sigma_deg: NonNeg | None = Field(
        None,
        description="predicted 1-sigma of X's rotation, largest axis, deg (refined X only)",
    )
    x_sigma_bound_mm: NonNeg | None = Field(
        None,
        description="x_sigma_mm without the intrinsics' share (robot + corner noise), mm",
    )
    x_sigma_bound_deg: NonNeg | None = Field(
        None,
        description="x_sigma_deg without the intrinsics' share (robot + corner noise), deg",
    )
    x_sigma_intrinsics_mm: NonNeg | None = Field(
        None, description="the intrinsics' share of X's translation 1-sigma, largest axis, mm"
    )
    x_sigma_intrinsics_deg: NonNeg | None = Field(
        None, description="the intrinsics' share of X's rotation 1-sigma, largest axis, deg"
    )
    intrinsics_covariance: Literal["stored", "stated", "derived"] | None = Field(
        None,
        description="where the intrinsics' covariance came from: stored with the intrinsics, "
        "stated, or derived from the hand-eye views (none stored)",
    )

    @model_serializer(mode="wrap")
    def _omit_absent(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return omit_none(handler(self), _HAND_EYE_ADDED)


class GraspResiduals(BaseModel):
    """Error (mm) from a pick or touch test over ``trials``, or the CAD tolerance (trials 0)."""

    model_config = FROZEN
    kind: Literal[ArtefactKind.GRASP] = ArtefactKind.GRASP
    source: GraspSource = Field(description="pick-test, touch-test or cad-tolerance")
    error_mm: NonNeg = Field(description="measured error (or the CAD tolerance), mm")
    trials: Count = Field(description="pick/touch trials (0 for cad-tolerance)")

    @model_validator(mode="after")
    def _trials(self) -> GraspResiduals:
        if self.source is not GraspSource.CAD_TOLERANCE and self.trials < 1:
            raise ValueError(f"a {self.source} residual needs trials >= 1")
        return self


class FiducialReferenceResiduals(BaseModel):
    """Noise floor of the reference measurement (mm, deg) and the frames it combined."""

    model_config = FROZEN
    kind: Literal[ArtefactKind.FIDUCIAL_REFERENCE] = ArtefactKind.FIDUCIAL_REFERENCE
    noise_translation_mm: NonNeg = Field(description="noise floor of the position, mm")
    noise_rotation_deg: NonNeg = Field(description="noise floor of the rotation, deg")
    frames_used: Annotated[int, Field(ge=1)] = Field(description="frames combined")


Residuals = Annotated[
    IntrinsicsResiduals | HandEyeResiduals | GraspResiduals | FiducialReferenceResiduals,
    Field(discriminator="kind"),
]

_RESIDUAL_MODELS: dict[ArtefactKind, type[BaseModel]] = {
    ArtefactKind.INTRINSICS: IntrinsicsResiduals,
    ArtefactKind.HAND_EYE: HandEyeResiduals,
    ArtefactKind.GRASP: GraspResiduals,
    ArtefactKind.FIDUCIAL_REFERENCE: FiducialReferenceResiduals,
}


class Unmeasured(BaseModel):
    """The residuals of an *imported* artefact: unknown, recorded as such, never invented.

    The one exception to "no residuals, no registration" (DESIGN §3): a calibration made by
    another tool (easy_handeye2, MoveIt Calibration, a bare camera_info) enters the registry
    graded ``imported-unmeasured`` and stays flagged in ``status`` and the pick log until it is
    measured here. ``unknown`` names every residual field of the kind; ``origin`` the tool;
    ``source`` the file; ``frames`` maps calwatch's frame names onto the file's (``base`` ->
    ``base_link``), so the translation of names is on record.
    """

    model_config = FROZEN
    kind: ArtefactKind
    unmeasured: Literal[True] = True
    origin: str = Field(pattern=TOKEN, description="the tool that made it, e.g. easy_handeye2")
    source: str = Field(min_length=1, description="the file it was imported from")
    frames: tuple[tuple[str, str], ...] = Field(
        (), description="(calwatch frame, source frame) pairs, e.g. (base, base_link)"
    )
    unknown: tuple[str, ...] = Field(description="the residual fields nobody measured")

    @model_validator(mode="after")
    def _names_every_field(self) -> Unmeasured:
        # Every required field, and only residual fields: a record stored before an optional
        # field was added still reads.
        model = _RESIDUAL_MODELS[self.kind].model_fields
        required = {n for n, f in model.items() if n != "kind" and f.is_required()}
        strangers = set(self.unknown) - (set(model) - {"kind"})
        if strangers or not required <= set(self.unknown):
            raise ValueError(
                f"unmeasured {self.kind} must list its residual fields {sorted(required)}"
                + (f", not {sorted(strangers)}" if strangers else "")
            )
        return self

    @classmethod
    def of(
        cls,
        kind: ArtefactKind,
        origin: str,
        source: str,
        frames: tuple[tuple[str, str], ...] = (),
    ) -> Unmeasured:
        """Every residual field of ``kind`` unknown."""
        fields = tuple(n for n in _RESIDUAL_MODELS[kind].model_fields if n != "kind")
        return cls(kind=kind, origin=origin, source=source, frames=frames, unknown=fields)

    def describe(self) -> str:
        """One line for status, show and the pick log."""
        mapped = ", ".join(f"{ours}={theirs}" for ours, theirs in self.frames)
        return f"imported from {self.origin} ({self.source}), unmeasured" + (
            f"; frames {mapped}" if mapped else ""
        )


def _residuals_tag(value: Any) -> str:
    if isinstance(value, Unmeasured) or (isinstance(value, dict) and value.get("unmeasured")):
        return "unmeasured"
    return "measured"


AnyResiduals = Annotated[
    Annotated[Residuals, Tag("measured")] | Annotated[Unmeasured, Tag("unmeasured")],
    Discriminator(_residuals_tag),
]
"""Measured residuals of the artefact's kind, or :class:`Unmeasured` (imported)."""
