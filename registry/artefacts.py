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
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

from registry.core.distortion import DistortionModel
from registry.core.mount import Setup
from registry.errors import HandEyeFrameMismatch, InvalidArtefact
from registry.model_base import FROZEN as _FROZEN
from registry.model_base import TOKEN as _TOKEN
from registry.model_base import ArtefactKind, GraspSource, omit_none
from registry.residuals import (
    AnyResiduals,
    FiducialReferenceResiduals,
    GraspResiduals,
    HandEyeResiduals,
    IntrinsicsResiduals,
    Residuals,
    Unmeasured,
)
from registry.transform_field import PlausibleTransform

__all__ = [
    "DISTORTION_COUNTS",
    "VERIFY_FIDUCIAL_PART",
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


DISTORTION_COUNTS: dict[DistortionModel, int] = {m: m.n_coefficients for m in DistortionModel}


class Status(StrEnum):
    """Active: the stream's current version. Rejected: failed a gate and not active."""

    ACTIVE = "active"
    INACTIVE = "inactive"
    REJECTED = "rejected"


VERIFY_FIDUCIAL_PART = "verify"
"""The ``part`` of the fiducial-reference stream of a camera's second fiducial (the monitor's
``verify_fiducial``): its own stream beside the re-anchoring fiducial's (``part`` absent), so
both have an active reference, through the same lineage, and old keys and hashes are unchanged."""


class StreamKey(BaseModel):
    """What a stream of versions is about: kind + camera serial + lens (+ part, gripper).

    ``part`` names the part of a grasp stream; of a fiducial-reference stream it is absent (the
    re-anchoring fiducial) or :data:`VERIFY_FIDUCIAL_PART` (the second fiducial)."""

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
        if (
            self.kind is ArtefactKind.FIDUCIAL_REFERENCE
            and self.part in (None, VERIFY_FIDUCIAL_PART)
            and self.gripper is None
        ):
            return self
        if self.kind is not ArtefactKind.GRASP and (self.part or self.gripper):
            raise ValueError(
                f"part/gripper only key grasp streams (and part {VERIFY_FIDUCIAL_PART!r} the "
                f"second fiducial's reference), not {self.kind}"
            )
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
    transform: PlausibleTransform
    robot: str
    cell: str
    provisional: Literal[True] | None = Field(
        None,
        description="true for an X re-anchored from the fiducial (method fiducial-reanchor): "
        "provisional until a verify, an explicit activation or a full recalibration confirms it",
    )

    @model_serializer(mode="wrap")
    def _omit_absent(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return omit_none(handler(self), ("provisional",))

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
    transform: PlausibleTransform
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
    transform: PlausibleTransform
    fiducial_spec: str
    check_pose: PlausibleTransform | None = None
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

# ---------------------------------------------------------------- artefact


_LINEAGE_ADDED = ("previous_hand_eye_version", "fiducial_reference_version", "check_id")
"""Lineage fields added after artefacts were registered: left out when absent."""


class Lineage(BaseModel):
    """Versions this artefact was made through (same camera and lens). A re-anchored hand-eye
    (method ``fiducial-reanchor``) also names the X it corrects, the fiducial reference it was
    anchored to and the check (``checks`` row id) that saw the drift."""

    model_config = _FROZEN
    intrinsics_version: Annotated[int, Field(ge=1)] | None = None
    hand_eye_version: Annotated[int, Field(ge=1)] | None = None
    previous_hand_eye_version: Annotated[int, Field(ge=1)] | None = None
    fiducial_reference_version: Annotated[int, Field(ge=1)] | None = None
    check_id: Annotated[int, Field(ge=1)] | None = None

    @model_serializer(mode="wrap")
    def _omit_absent(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return omit_none(handler(self), _LINEAGE_ADDED)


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
        if (
            isinstance(self.payload, IntrinsicsPayload)
            and isinstance(self.residuals, IntrinsicsResiduals)
            and self.residuals.covariance is not None
            and len(self.residuals.covariance) != 4 + len(self.payload.distortion)
        ):
            raise ValueError(
                f"intrinsics covariance is {len(self.residuals.covariance)} x "
                f"{len(self.residuals.covariance)}, expected {4 + len(self.payload.distortion)} "
                f"(fx, fy, cx, cy and the {len(self.payload.distortion)} coefficients of "
                f"{self.payload.distortion_model})"
            )
        lin = self.lineage
        if kind in (ArtefactKind.INTRINSICS, ArtefactKind.GRASP) and (
            lin.intrinsics_version or lin.hand_eye_version
        ):
            raise ValueError(f"{kind} artefacts have no lineage")
        if kind is ArtefactKind.HAND_EYE and (
            lin.intrinsics_version is None or lin.hand_eye_version is not None
        ):
            raise ValueError("a hand-eye artefact's lineage is the intrinsics version it used")
        reanchor = (lin.previous_hand_eye_version, lin.fiducial_reference_version)
        if any(v is not None for v in (*reanchor, lin.check_id)) and (
            kind is not ArtefactKind.HAND_EYE or None in reanchor
        ):
            raise ValueError(
                "previous_hand_eye_version, fiducial_reference_version and check_id are the "
                "lineage of a re-anchored hand-eye (the first two together)"
            )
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
