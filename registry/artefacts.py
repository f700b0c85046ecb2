"""What a calibration artefact is: kinds, stream keys, payloads, residuals, lineage, provenance.

Frozen pydantic models. Solvers build them directly::

    Artefact(
        key=StreamKey(kind=ArtefactKind.HAND_EYE, camera="21471234", lens="kowa-lm8hc-f4"),
        payload=HandEyePayload(setup=Setup.EYE_IN_HAND, transform=T_flange_cam,
                               robot="ur10e", cell="cell-3"),
        residuals=HandEyeResiduals(...),
        lineage=Lineage(intrinsics_version=3),
    )

Transforms are :class:`~registry.core.frames.FramedTransform` in memory and their ``to_dict()``
form (parent, child, row-major 4x4 in metres) in JSON. The content hash is the SHA-256 of the
canonical JSON of ``key + payload + residuals + lineage`` (sorted keys, no whitespace, floats in
shortest round-trip form), so equal content has an equal hash on every machine.
"""

from __future__ import annotations

import hashlib
import json
from enum import StrEnum
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PlainSerializer,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.core.plausible import translation_problem
from registry.errors import HandEyeFrameMismatch, InvalidArtefact, InvalidInput, InvalidTransform

__all__ = [
    "DISTORTION_COUNTS",
    "Artefact",
    "ArtefactKind",
    "ArtefactVersion",
    "DistortionModel",
    "FiducialReferencePayload",
    "FiducialReferenceResiduals",
    "GraspPayload",
    "GraspResiduals",
    "GraspSource",
    "HandEyePayload",
    "HandEyeResiduals",
    "IntrinsicsPayload",
    "IntrinsicsResiduals",
    "Lineage",
    "Payload",
    "Provenance",
    "Residuals",
    "Status",
    "StreamKey",
    "Unmeasured",
    "canonical_json",
    "describe_validation_error",
]


class ArtefactKind(StrEnum):
    INTRINSICS = "intrinsics"
    HAND_EYE = "hand-eye"
    GRASP = "grasp"
    FIDUCIAL_REFERENCE = "fiducial-reference"


DISTORTION_COUNTS: dict[DistortionModel, int] = {m: m.n_coefficients for m in DistortionModel}


class GraspSource(StrEnum):
    """Where a grasp residual comes from: measured by picking or touching, or CAD's tolerance."""

    PICK_TEST = "pick-test"
    TOUCH_TEST = "touch-test"
    CAD_TOLERANCE = "cad-tolerance"


class Status(StrEnum):
    """Active: the stream's current version. Rejected: failed a gate and not active."""

    ACTIVE = "active"
    INACTIVE = "inactive"
    REJECTED = "rejected"


def _to_transform(value: Any) -> FramedTransform:
    if isinstance(value, FramedTransform):
        T = value
    elif isinstance(value, dict):
        T = FramedTransform.from_dict(value)
    else:
        raise InvalidInput(f"expected a framed transform {{parent, child, matrix}}, got {value!r}")
    implausible = translation_problem(T.t)
    if implausible is not None:
        raise InvalidTransform(T.name, implausible)
    return T


Transform = Annotated[
    FramedTransform,
    BeforeValidator(_to_transform),
    PlainSerializer(lambda T: T.to_dict(), return_type=dict),
]
"""A :class:`FramedTransform` field, serialised as ``{parent, child, matrix}`` (row-major, m):
finite, rigid (orthonormal rotation, checked by the transform) and no longer than a cell
(:data:`~registry.core.plausible.MAX_TRANSLATION_M`)."""

# allow_inf_nan=False: no float field of any artefact model takes NaN or infinity, from Python,
# JSON (``Infinity``, ``NaN``) or strings ("inf"); a residual of infinity is not a residual.
_FROZEN = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False)
_TOKEN = r"^[A-Za-z0-9][A-Za-z0-9._:+\-]{0,127}$"
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Count = Annotated[int, Field(ge=0)]


class StreamKey(BaseModel):
    """What a stream of versions is about: kind + camera serial + lens (+ part, gripper)."""

    model_config = _FROZEN
    kind: ArtefactKind
    camera: str = Field(pattern=_TOKEN)
    lens: str = Field(pattern=_TOKEN)
    part: str | None = Field(default=None, pattern=_TOKEN)
    gripper: str | None = Field(default=None, pattern=_TOKEN)

    @model_validator(mode="after")
    def _part_only_for_grasp(self) -> StreamKey:
        if self.kind is ArtefactKind.GRASP and self.part is None:
            raise ValueError("a grasp stream needs a part (--part)")
        if self.kind is not ArtefactKind.GRASP and (self.part or self.gripper):
            raise ValueError(f"part/gripper only key grasp streams, not {self.kind}")
        return self

    def __str__(self) -> str:
        extra = "".join(
            f" {n}={v}" for n, v in (("part", self.part), ("gripper", self.gripper)) if v
        )
        return f"{self.kind} stream camera={self.camera} lens={self.lens}{extra}"


# ---------------------------------------------------------------- payloads


class IntrinsicsPayload(BaseModel):
    """Camera matrix ``K`` (3x3, px, row-major), distortion, image size in pixels."""

    model_config = _FROZEN
    kind: Literal[ArtefactKind.INTRINSICS] = ArtefactKind.INTRINSICS
    K: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
    distortion_model: DistortionModel
    distortion: tuple[float, ...]
    image_width_px: int = Field(gt=0)
    image_height_px: int = Field(gt=0)
    target_spec: str | None = None

    @model_validator(mode="after")
    def _check(self) -> IntrinsicsPayload:
        K = np.array(self.K)
        if not np.all(np.isfinite(K)) or not np.all(np.isfinite(self.distortion)):
            raise ValueError("K or distortion contains NaN or infinity")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[1, 0] or K[2, 0] or K[2, 1] or K[2, 2] != 1.0:
            raise ValueError(
                f"K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {K.tolist()}"
            )
        n = DISTORTION_COUNTS[self.distortion_model]
        if len(self.distortion) != n:
            raise ValueError(
                f"distortion model {self.distortion_model} has {n} coefficients, "
                f"got {len(self.distortion)}"
            )
        return self

    @property
    def K_array(self) -> np.ndarray:
        """``K`` as a (3, 3) float64 array, pixels."""
        return np.array(self.K, dtype=np.float64)


class HandEyePayload(BaseModel):
    """X: ``T_flange_cam`` (eye-in-hand) or ``T_base_cam`` (eye-to-hand), metres."""

    model_config = _FROZEN
    kind: Literal[ArtefactKind.HAND_EYE] = ArtefactKind.HAND_EYE
    setup: Setup
    transform: Transform
    robot: str
    cell: str

    @model_validator(mode="after")
    def _frames_fit_setup(self) -> HandEyePayload:
        parent = "flange" if self.setup is Setup.EYE_IN_HAND else "base"
        if (self.transform.parent, self.transform.child) != (parent, "cam"):
            raise HandEyeFrameMismatch(self.setup.value, self.transform.name, f"T_{parent}_cam")
        return self


class GraspPayload(BaseModel):
    """``T_obj_grasp`` (the user's "T_grasp_obj"): grasp frame in the object frame, metres."""

    model_config = _FROZEN
    kind: Literal[ArtefactKind.GRASP] = ArtefactKind.GRASP
    transform: Transform
    part: str
    gripper: str | None = None

    @model_validator(mode="after")
    def _frames(self) -> GraspPayload:
        if (self.transform.parent, self.transform.child) != ("obj", "grasp"):
            raise InvalidArtefact(f"a grasp offset is T_obj_grasp, got {self.transform.name}")
        return self


class FiducialReferencePayload(BaseModel):
    """``T_base_fid`` measured at commissioning; eye-in-hand adds the check pose
    ``T_base_flange`` (the robot pose the check is taken from). ``covariance``: (6, 6)
    row-major covariance of ``(dtheta rad, dt m)`` of ``T_base_fid`` in ``base`` (the
    convention of :mod:`registry.core.fiducial_measurement`), so checks test drift per axis."""

    model_config = _FROZEN
    kind: Literal[ArtefactKind.FIDUCIAL_REFERENCE] = ArtefactKind.FIDUCIAL_REFERENCE
    transform: Transform
    fiducial_spec: str
    check_pose: Transform | None = None
    covariance: tuple[tuple[float, ...], ...] | None = None

    @model_validator(mode="after")
    def _frames(self) -> FiducialReferencePayload:
        if (self.transform.parent, self.transform.child) != ("base", "fid"):
            raise InvalidArtefact(f"a fiducial reference is T_base_fid, got {self.transform.name}")
        cp = self.check_pose
        if cp is not None and (cp.parent, cp.child) != ("base", "flange"):
            raise InvalidArtefact(f"a check pose is T_base_flange, got {cp.name}")
        if self.covariance is not None:
            C = np.array(self.covariance, dtype=np.float64)
            if C.shape != (6, 6) or not np.all(np.isfinite(C)) or not np.allclose(C, C.T):
                raise InvalidArtefact(
                    f"fiducial covariance must be a finite symmetric 6x6, got shape {C.shape}"
                )
        return self


Payload = Annotated[
    IntrinsicsPayload | HandEyePayload | GraspPayload | FiducialReferencePayload,
    Field(discriminator="kind"),
]

# ---------------------------------------------------------------- residuals


class IntrinsicsResiduals(BaseModel):
    """RMS and per-view reprojection error (px), views used/rejected, image coverage (0..1)."""

    model_config = _FROZEN
    kind: Literal[ArtefactKind.INTRINSICS] = ArtefactKind.INTRINSICS
    rms_px: NonNeg = Field(description="RMS reprojection error over all views, px")
    per_view_px: tuple[NonNeg, ...] = Field((), description="RMS per view, px")
    views_used: Count = Field(description="views in the final solve")
    views_rejected: Count = Field(0, description="views rejected as outliers")
    coverage: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        description="fraction of the image covered by detected points, 0..1"
    )


class HandEyeResiduals(BaseModel):
    """Fixed-target consistency, reprojection, method agreement, data diversity, method choice."""

    model_config = _FROZEN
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


class GraspResiduals(BaseModel):
    """Error (mm) from a pick or touch test over ``trials``, or the CAD tolerance (trials 0)."""

    model_config = _FROZEN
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

    model_config = _FROZEN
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

    model_config = _FROZEN
    kind: ArtefactKind
    unmeasured: Literal[True] = True
    origin: str = Field(pattern=_TOKEN, description="the tool that made it, e.g. easy_handeye2")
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

# ---------------------------------------------------------------- artefact


class Lineage(BaseModel):
    """Versions this artefact was made through (same camera and lens)."""

    model_config = _FROZEN
    intrinsics_version: Annotated[int, Field(ge=1)] | None = None
    hand_eye_version: Annotated[int, Field(ge=1)] | None = None


class Artefact(BaseModel):
    """The content of one version: key, payload, residuals, lineage (what the hash covers).

    ``residuals`` may be ``None`` only so that a file without them can be read and then refused
    by name (:class:`~registry.errors.MissingResiduals`) at registration; an imported artefact
    says :class:`Unmeasured` instead (see :attr:`unmeasured`).
    """

    model_config = _FROZEN
    key: StreamKey
    payload: Payload
    residuals: AnyResiduals | None
    lineage: Lineage = Lineage()

    @model_validator(mode="after")
    def _consistent(self) -> Artefact:
        kind = self.key.kind
        if self.payload.kind is not kind:
            raise ValueError(f"payload is {self.payload.kind} but the key is {kind}")
        if self.residuals is not None and self.residuals.kind is not kind:
            raise ValueError(f"residuals are {self.residuals.kind} but the key is {kind}")
        if isinstance(self.payload, GraspPayload) and (
            (self.payload.part, self.payload.gripper) != (self.key.part, self.key.gripper)
        ):
            raise ValueError("grasp payload part/gripper differ from the stream key")
        lin = self.lineage
        if kind in (ArtefactKind.INTRINSICS, ArtefactKind.GRASP) and (
            lin.intrinsics_version or lin.hand_eye_version
        ):
            raise ValueError(f"{kind} artefacts have no lineage")
        if kind is ArtefactKind.HAND_EYE and (
            lin.intrinsics_version is None or lin.hand_eye_version is not None
        ):
            raise ValueError("a hand-eye artefact's lineage is the intrinsics version it used")
        if kind is ArtefactKind.FIDUCIAL_REFERENCE and (
            lin.intrinsics_version is None or lin.hand_eye_version is None
        ):
            raise ValueError("a fiducial reference's lineage is its intrinsics + hand-eye versions")
        return self

    @property
    def unmeasured(self) -> Unmeasured | None:
        """The import record when nobody measured this artefact's residuals, else ``None``."""
        return self.residuals if isinstance(self.residuals, Unmeasured) else None

    @property
    def measured(self) -> Residuals | None:
        """The measured residuals, or ``None`` (missing or unmeasured)."""
        res = self.residuals
        return None if res is None or isinstance(res, Unmeasured) else res

    def content_hash(self) -> str:
        """``sha256:<hex>`` of :func:`canonical_json` of this artefact."""
        digest = hashlib.sha256(canonical_json(self.model_dump(mode="json")).encode()).hexdigest()
        return f"sha256:{digest}"


def canonical_json(data: Any) -> str:
    """Sorted keys, no whitespace, shortest round-trip floats, no NaN: one text per content."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


class Provenance(BaseModel):
    """Who registered a version, when (int ns UTC), why, and what solved it from which data."""

    model_config = _FROZEN
    author: str
    reason: str
    created_ns: int
    software_version: str
    opencv_version: str
    dataset_hash: str | None = None


class ArtefactVersion(BaseModel):
    """One immutable stored version, with its status at the time it was read."""

    model_config = _FROZEN
    artefact: Artefact
    version: Annotated[int, Field(ge=1)]
    content_hash: str
    provenance: Provenance
    status: Status
    gate_failures: tuple[str, ...] = ()

    @field_validator("content_hash")
    @classmethod
    def _hash_form(cls, v: str) -> str:
        if not v.startswith("sha256:") or len(v) != 71:
            raise ValueError(f"content hash must be sha256:<64 hex>, got {v!r}")
        return v

    @property
    def key(self) -> StreamKey:
        return self.artefact.key


def describe_validation_error(exc: ValidationError) -> str:
    """One line naming each failing field and why (for error messages), without pydantic URLs."""
    parts = []
    for err in exc.errors(include_url=False):
        loc = ".".join(str(p) for p in err["loc"]) or "value"
        msg = str(err["msg"]).removeprefix("Value error, ")
        parts.append(f"{loc}: {msg}")
    return "; ".join(parts)
